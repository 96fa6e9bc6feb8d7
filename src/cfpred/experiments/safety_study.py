"""How PBVS fares under the safety monitor's torque stop, at several thresholds, on the simulated workcell.

The offline collection on a robot runs PBVS through the real robot's env, whose safety monitor stops the arm
when an external joint torque passes its threshold (libfranka's example values by default). Whether a
careful controller's insertions stay under those thresholds decides how much of a robot dataset is cut short,
and so how many success images the classifiers get. This study plays the same seeded PBVS episodes at each
threshold scale and counts how each ended; the ground truth (how deep the peg was when the arm stopped) comes
from the simulated world, which only a study may read.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS, SafetyLimits
from cfpred.tables import format_table

SCALES = (1.0, 1.5, 2.0, 2.5, 3.0)
"""Threshold scales the study tries by default (times libfranka's example thresholds)."""


def pbvs_under_thresholds(
    scales: tuple[float, ...] = SCALES, episodes: int = 30, seed: int = 10, max_steps: int = 100
) -> list[dict[str, Any]]:
    """One row per scale: of ``episodes`` PBVS episodes (seeds ``seed`` ...), how many inserted, were stopped by
    the torque threshold, by a reflex (Franka's torque limits) or ran out of steps; and the peg's median depth
    at the torque stops (mm).

    Raises:
        ValueError: a scale that is not positive, or thresholds that SafetyLimits refuses.
    """
    from cfpred.controllers.factory import make_controller
    from cfpred.controllers.settings import ControllerSettings
    from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
    from cfpred.robot.success import KinematicSuccess
    from cfpred.robot.workcell import SimulatedWorkcell

    if any(not scale > 0 for scale in scales):
        raise ValueError(f"threshold scales must be positive, got {scales}")
    rows = []
    for scale in scales:
        limits = scaled_limits(scale)
        cell = SimulatedWorkcell(seed=seed)
        target = cell.teach()
        env = PegInHoleRealEnv(cell.driver, cell.camera, target, KinematicSuccess(target), safety=limits)
        counts = dict.fromkeys(("inserted", "torque_stop", "reflex", "time_limit"), 0)
        stop_depths = []
        for episode in range(episodes):
            controller = make_controller("pbvs", ControllerSettings())
            controller.reset(seed=seed + episode)
            observation, info = env.reset(seed=seed + episode)
            outcome = "time_limit"
            for _ in range(max_steps):
                depth = cell.world.ground_truth()["insertion_depth"]  # before the stop's retract moves the peg
                observation, _, terminated, truncated, info = env.step(controller.act(observation, info)[0])
                ended_by = info["ended_by"] or ""
                if terminated:
                    outcome = "inserted"
                elif ended_by == "reflex":
                    outcome = "reflex"
                elif ended_by.startswith("torque stop"):
                    outcome = "torque_stop"
                    stop_depths.append(1000 * depth)
                if terminated or truncated:
                    break
            counts[outcome] += 1
        cell.close()
        rows.append(
            {
                "scale": scale,
                "thresholds_nm": list(limits.torque_thresholds),
                "episodes": episodes,
                **counts,
                "median_stop_depth_mm": float(np.median(stop_depths)) if stop_depths else None,
            }
        )
    return rows


def study_table(rows: list[dict[str, Any]]) -> str:
    """The study's rows as a Markdown table."""
    headers = ["threshold scale", "joint 1-2 threshold (Nm)", "episodes", "inserted", "torque stop", "reflex"]
    headers += ["time limit", "median depth at a torque stop (mm)"]
    body = [
        [
            f"{row['scale']:g}",
            f"{row['thresholds_nm'][0]:g}",
            row["episodes"],
            row["inserted"],
            row["torque_stop"],
            row["reflex"],
            row["time_limit"],
            "n/a" if row["median_stop_depth_mm"] is None else f"{row['median_stop_depth_mm']:.1f}",
        ]
        for row in rows
    ]
    return format_table(headers, body)


def scaled_limits(scale: float) -> SafetyLimits:
    """The default limits with the torque thresholds ``scale`` times libfranka's example values."""
    return dataclasses.replace(SafetyLimits(), torque_thresholds=tuple(scale * t for t in DEFAULT_TORQUE_THRESHOLDS))
