"""Where a robot run's policy meets the safety monitor: the peg's place and speed before each stop.

Replays a finished ``train-policy --robot simulated`` run (the protocol's ``OUT/policy``) on its own
simulated workcell, on fresh seeded episodes, and reads the simulator's ground truth after every step: the
peg tip's depth below the hole's entrance, its distance from the hole's axis, its speed along the axis, and
the largest external joint torque the driver reads. Per episode it keeps

- the step before the episode's end (for a torque stop or reflex: the last reading before the arm was
  stopped and lifted, whose torque says whether force built up or came in one control period), and
- the step at which the tip first came within :data:`ENTRANCE_BAND` of the entrance (depth above
  ``-ENTRANCE_BAND``): how fast and how far off the axis the peg arrived there, on the same footing for
  the episodes that inserted and those that were stopped, and how far the run's psi was off there: its
  gamma = 0 position on the step before (the ``info["psi"]`` the policy's state was built from), against
  where the target then stood in the end-effector's frame (the target of the peg's grasp, as the GVF's
  cumulant is), in that frame's x-y plane, across the approach axis. The table splits that error into its
  mean over the replay's episodes (a bias, which a policy can learn to allow for) and each episode's
  scatter about it (which it cannot): a peg that arrives off the axis while psi's scatter is small points
  at the policy; one that arrives where it is large, at the GVF.

The policy acts as in training (sampled actions, ``sample=True``) or as in the scenarios (deterministic),
with the peg at the taught grasp or at a grasp drawn for each episode (``drawn_grasps``: as the protocol's
training episodes after the grasp change).
"""

from __future__ import annotations

import itertools
import logging
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.episodes import Policy, Step, deterministic, run_episode
from cfpred.progress import Progress
from cfpred.robot.target import TaughtTarget
from cfpred.seeding import stream_seed
from cfpred.sim.world import CONTROL_DT
from cfpred.tables import format_table

logger = logging.getLogger(__name__)

ENTRANCE_BAND = 0.005
"""m: the tip counts as arriving at the entrance once it is less than this far above it."""
STOP_EPISODES = "stop-episodes"
"""The random stream (:mod:`cfpred.seeding`) of the replay's episode resets: apart from training's."""
STOP_GRASPS = "stop-grasps"
"""The random stream of the replay's drawn grasps."""


def _reading(cell: Any, target: TaughtTarget, predicted: np.ndarray | None) -> dict[str, Any]:
    """The ground truth and the driver's torques now, in mm and Nm, and ``predicted`` (psi's gamma = 0
    position read on the step before, m, or None) less where the grasp's target stands now: its x and y in
    the end-effector's frame, mm."""
    truth = cell.world.ground_truth()
    reading = cell.driver.read()
    position = cell.grasp_target(target).relative_to(reading.ee_pose)[:3]
    return {
        "depth": 1000 * float(truth["insertion_depth"]),
        "lateral": 1000 * float(truth["lateral_error"]),
        "torque": float(np.max(np.abs(reading.external_torques))),
        "psi_error_xy": None if predicted is None else [1000 * float(e) for e in (predicted - position)[:2]],
    }


def episode_figures(readings: list[dict[str, Any]], ending: str) -> dict[str, Any]:
    """One episode's figures from its per-step readings (the last one after the stop's lift, if any)."""
    before = readings[-2] if len(readings) > 1 else readings[-1]
    speeds = [(b["depth"] - a["depth"]) / CONTROL_DT for a, b in itertools.pairwise(readings)]
    arrival = next((i for i, r in enumerate(readings) if r["depth"] > -1000 * ENTRANCE_BAND), None)
    return {
        "ending": ending,
        "steps": len(readings),
        "depth_before_end": before["depth"],
        "lateral_before_end": before["lateral"],
        "torque_before_end": before["torque"],
        "arrival_speed": speeds[arrival - 1] if arrival else None,  # mm/s along the axis, + downwards
        "arrival_lateral": readings[arrival]["lateral"] if arrival is not None else None,
        "arrival_psi_error_xy": readings[arrival]["psi_error_xy"] if arrival is not None else None,
    }


def _replay_episode(env: Any, cell: Any, policy: Policy, seed: int) -> tuple[str, list[dict[str, Any]]]:
    """One seeded episode: what ended it (``time limit`` when nothing else did) and its per-step readings."""
    readings: list[dict[str, Any]] = []
    target = env.get_wrapper_attr("target")
    predicted: np.ndarray | None = None  # psi's gamma = 0 position on the step before

    def read(step: Step) -> None:
        nonlocal predicted
        if "psi" not in step.info:
            raise ValueError("the run's state and reward read no psi: this replay scores psi where the peg arrives")
        readings.append(_reading(cell, target, predicted))
        predicted = step.info["psi"][:3]

    played = run_episode(env, policy, seed, on_step=read)
    return played.ending or "time limit", readings


def replay_stops(
    run_dir: Path, episodes: int = 40, seed: int = 0, sample: bool = True, drawn_grasps: bool = False
) -> list[dict[str, Any]]:
    """One row per replayed episode of the run's final policy on its simulated workcell.

    Raises:
        FileNotFoundError: the run has not been trained to the end.
        ValueError: the run is not on the simulated workcell (a real arm has no ground truth to read), or its
            policy reads no psi.
    """
    from cfpred.rl.train import load_finished_run

    config, env, agent = load_finished_run(Path(run_dir))
    try:
        if config.robot != "simulated":
            raise ValueError(f"{run_dir} ran on robot {config.robot!r}: only the simulated workcell's truth is known")
        cell = env.get_wrapper_attr("workcell")
        sampled: Policy = lambda observation, _: agent.predict(observation, deterministic=False)[0]
        policy = sampled if sample else deterministic(agent)
        rows = []
        progress = Progress(logger, episodes, "episodes")
        for episode in range(episodes):
            if drawn_grasps:
                cell.regrasp(np.random.default_rng(stream_seed(seed, STOP_GRASPS, episode)))
            ending, readings = _replay_episode(env, cell, policy, stream_seed(seed, STOP_EPISODES, episode))
            rows.append(episode_figures(readings, ending))
            progress.step(f"episode {episode}: {rows[-1]['ending']}")
        cell.nominal_grasp()
    finally:
        env.close()
    return rows


def _kind(ending: str) -> str:
    """``torque stop`` for any joint's, else the ending itself."""
    return "torque stop" if ending.startswith("torque stop") else ending


def _median(values: list[float | None]) -> float | str:
    """The median of the known values; ``-`` where none is (no episode of the group reached the entrance)."""
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else "-"


def stops_table(rows: list[dict[str, Any]]) -> str:
    """Per ending: episodes, and medians of the step before the end and of the arrival at the entrance; then
    psi's mean error arriving (its bias), which the table's last column is each episode's scatter about."""
    errors = [r["arrival_psi_error_xy"] for r in rows if r["arrival_psi_error_xy"] is not None]
    bias = np.mean(errors, axis=0) if errors else np.zeros(2)

    def scatter(row: dict[str, Any]) -> float | None:
        error = row["arrival_psi_error_xy"]
        return None if error is None else float(np.linalg.norm(np.asarray(error) - bias))

    kinds = sorted({_kind(r["ending"]) for r in rows}, key=lambda k: (k != "success", k))
    body = []
    for kind in kinds:
        group = [r for r in rows if _kind(r["ending"]) == kind]
        body.append(
            [
                kind,
                len(group),
                _median([r["depth_before_end"] for r in group]),
                _median([r["lateral_before_end"] for r in group]),
                _median([r["torque_before_end"] for r in group]),
                _median([r["arrival_speed"] for r in group]),
                _median([r["arrival_lateral"] for r in group]),
                _median([scatter(r) for r in group]),
            ]
        )
    headers = ["ending", "episodes", "depth before the end (mm)", "off axis before the end (mm)"]
    headers += ["largest torque before the end (Nm)", "speed arriving at the entrance (mm/s)"]
    headers += ["off axis arriving (mm)", "psi's scatter arriving (mm)"]
    table = format_table(headers, body)
    if not errors:
        return table
    return (
        f"{table}\npsi's gamma = 0 position arriving, less where the target stood (end-effector x, y; mean over "
        f"{len(errors)} episodes): {bias[0]:.2f}, {bias[1]:.2f} mm; the scatter is each episode's distance from it"
    )
