"""``cfpred experiment slot-following``: how far a GVF's psi follows a moved slot.

A policy trained at a fixed slot acts on psi and the joint torques only, so it can find a moved slot before
touching it only if psi moves with the slot. This measures that on the simulated workcell: along PBVS
episodes towards the taught target, the arm is held every :data:`PROBE_INTERVAL` steps while the slot is
moved by ``shift`` along the base's x and then its y axis, the wrist image is rendered again, and psi's
gamma = 0 position (the next step's target position seen from the end-effector) is compared before and
after. The *follow ratio* is psi's change projected on the true change of the target seen from the
end-effector, over that change's squared length: 1 when psi moves with the slot, 0 when it ignores the image
of it (its joints say where the taught slot stands).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cfpred.tables import format_table

if TYPE_CHECKING:
    from cfpred.gvf.model import GVFModel
    from cfpred.robot.workcell import SimulatedWorkcell

PROBE_START, PROBE_INTERVAL = 5, 15
"""The step of an episode's first probe (PBVS still approaching) and the steps between two probes."""
EPISODE_STEPS = 60
"""Steps of each PBVS episode (the probes at 5, 20, 35 and 50: from the approach to the hole)."""


def follow_ratios(run: Path, episodes: int = 12, shift: float = 0.01, seed: int = 0) -> dict[str, Any]:
    """The follow ratios of the GVF in ``run/gvf`` on PBVS episodes to the target in ``run/target.json`` (a
    protocol's directory), seeded ``seed`` to ``seed + episodes - 1``.

    Returns:
        ``{"run", "gvf_reads_joints", "shift_m", "probes", "median", "quartiles"}`` (the ratios' median and
        25th and 75th percentiles).

    Raises:
        GVFModelError, TargetError: ``run`` holds no finished GVF or no taught target.
        ValueError: the GVF reads no image (nothing of a moved slot could reach it).
    """
    from cfpred.controllers.factory import make_controller
    from cfpred.controllers.settings import ControllerSettings
    from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
    from cfpred.gvf import load
    from cfpred.robot.success import KinematicSuccess
    from cfpred.robot.target import TaughtTarget
    from cfpred.robot.workcell import SimulatedWorkcell

    model = load(run / "gvf")
    if not model.image_size:
        raise ValueError(f"the GVF in {run / 'gvf'} reads no image: a moved slot cannot change its predictions")
    target = TaughtTarget.load(run / "target.json")
    cell = SimulatedWorkcell(image_size=model.image_size, seed=seed)
    env = PegInHoleRealEnv(cell.driver, cell.camera, target, KinematicSuccess(target), model.image_size)
    ratios = []
    try:
        for episode_seed in range(seed, seed + episodes):
            controller = make_controller("pbvs", ControllerSettings())
            controller.reset(seed=episode_seed)
            observation, info = env.reset(seed=episode_seed)
            for step in range(EPISODE_STEPS):
                if step % PROBE_INTERVAL == PROBE_START:
                    ratios += [_probe(cell, model, observation, np.array(axis) * shift) for axis in ((1, 0), (0, 1))]
                observation, _, terminated, truncated, info = env.step(controller.act(observation, info)[0])
                if terminated or truncated:
                    break
    finally:
        cell.close()  # the env's driver and camera are the cell's
    quartiles = np.percentile(ratios, [25, 75])
    return {
        "run": str(run),
        "gvf_reads_joints": model.network_config.read_joints,
        "shift_m": shift,
        "probes": len(ratios),
        "median": round(float(np.median(ratios)), 3),
        "quartiles": [round(float(q), 3) for q in quartiles],
    }


def _probe(cell: SimulatedWorkcell, model: GVFModel, observation: dict[str, np.ndarray], shift: np.ndarray) -> float:
    """One follow ratio: the slot moved by ``shift`` (x, y; m) with the arm held, then put back."""
    before = model.predict(observation)[:3]
    rotation = cell.driver.read().ee_pose[:3, :3]
    cell.move_slot(shift)
    image = cell.camera.frame()
    cell.move_slot(np.zeros(2))
    after = model.predict({**observation, "image": image})[:3]
    true = rotation.T @ np.array([shift[0], shift[1], 0.0])  # the target's move, seen from the end-effector
    return float((after - before) @ true / (true @ true))


def report(paths: list[Path]) -> str:
    """The saved figures of ``paths`` as one table, a row each."""
    rows = []
    for path in paths:
        figures = json.loads(path.read_text())
        rows.append(
            [
                path.stem,
                "yes" if figures["gvf_reads_joints"] else "no",
                f"{1000 * figures['shift_m']:g}",
                figures["probes"],
                f"{figures['median']:.2f}",
                f"{figures['quartiles'][0]:.2f} to {figures['quartiles'][1]:.2f}",
            ]
        )
    header = ["run", "GVF reads joints", "slot moved (mm)", "probes", "follow ratio: median", "quartiles"]
    return format_table(header, rows)
