"""What the simulated workcell's fingers do to the pegs it feeds them (``cfpred experiment grasp-study``).

A grasp change by the gripper (:class:`~cfpred.robot.workcell.SimulatedGripper`) holds the peg where the
fingers leave it, not at the grasp the cell drew: squaring up a peg fed a little askew turns and shifts it.
This study draws grasps and feeds as :meth:`~cfpred.robot.workcell.SimulatedWorkcell.regrasp` does, grasps
each one on the bench and prints how far the held grasp lies from the drawn one, what of the peg's pose a
layout cannot hold (and the workcell drops), and what a grasp costs.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cfpred.seeding import stream_seed
from cfpred.tables import format_table

GRASP_STUDY_KEY = "grasp_study"
"""The study's seed stream (:func:`cfpred.seeding.stream_seed`)."""

_MEASURES = (
    ("held offset - drawn offset (mm)", "offset_mm"),
    ("held tilt - drawn tilt (deg)", "tilt_deg"),
    ("finger width - peg width (mm)", "width_mm"),
    ("left: shift along the closing axis (mm)", "shift_mm"),
    ("left: shift across the pads (mm)", "across_mm"),
    ("left: rotation about the pads' width axis (deg)", "roll_deg"),
    ("left: rotation about the approach axis (deg)", "yaw_deg"),
    ("fed askew: rotation about the pads' width axis (deg)", "fed_roll_deg"),
    ("fed askew: rotation about the approach axis (deg)", "fed_yaw_deg"),
)


def grasp_study(draws: int, seed: int) -> dict[str, Any]:
    """Grasps ``draws`` pegs fed as the simulated workcell feeds them (each draw's generator from ``seed``);
    returns each measure's absolute values (:data:`_MEASURES`), the grasps that held, and the time per grasp.

    Raises:
        ValueError: ``draws`` is below 1.
    """
    from cfpred.robot.gripper import GRASP_EPSILON
    from cfpred.robot.workcell import SimulatedGripper, centre_layout, fed_at, random_grasp
    from cfpred.sim.scene import SceneConfig

    if draws < 1:
        raise ValueError(f"draws must be >= 1, got {draws}")
    scene = SceneConfig()
    gripper = SimulatedGripper(scene, scene.peg_width)
    values: dict[str, list[float]] = {key: [] for _, key in _MEASURES}
    held, seconds = 0, 0.0
    for draw in range(draws):
        rng = np.random.default_rng(stream_seed(seed, GRASP_STUDY_KEY, draw))
        drawn = random_grasp(centre_layout(), rng)
        fed = fed_at(drawn, rng)
        gripper.open()
        gripper.feed(fed)
        start = time.perf_counter()
        held += gripper.grasp()
        seconds += time.perf_counter() - start
        outcome = gripper.outcome
        assert outcome is not None  # a grasp leaves one
        shift, across, roll, yaw = outcome.residual
        for key, value in (
            ("offset_mm", 1000 * (outcome.offset - fed.offset)),
            ("tilt_deg", np.rad2deg(outcome.tilt - fed.tilt)),
            ("width_mm", 1000 * (outcome.width - scene.peg_width)),
            ("shift_mm", 1000 * shift),
            ("across_mm", 1000 * across),
            ("roll_deg", np.rad2deg(roll)),
            ("yaw_deg", np.rad2deg(yaw)),
            ("fed_roll_deg", np.rad2deg(fed.roll)),
            ("fed_yaw_deg", np.rad2deg(fed.yaw)),
        ):
            values[key].append(abs(float(value)))
    return {
        "draws": draws,
        "seed": seed,
        "held": held,
        "epsilon_mm": 1000 * GRASP_EPSILON,
        "ms_per_grasp": round(1000 * seconds / draws, 2),
        "absolute": values,
    }


def grasp_study_table(figures: dict[str, Any]) -> str:
    """The study's table: median, 95th percentile and largest of each measure's absolute value."""
    rows = [
        [name, *(f"{np.percentile(figures['absolute'][key], q):.3f}" for q in (50, 95, 100))] for name, key in _MEASURES
    ]
    summary = (
        f"{figures['held']} of {figures['draws']} grasps held (fingers within {figures['epsilon_mm']:g} mm of the "
        f"peg's width); {figures['ms_per_grasp']} ms of physics per grasp"
    )
    return f"{format_table(['absolute value', 'median', '95th percentile', 'largest'], rows)}\n{summary}"
