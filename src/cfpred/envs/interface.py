"""What both peg-in-hole envs show a policy: their action and observation spaces, and action checks.

The simulator's env (:class:`~cfpred.envs.peg_in_hole.PegInHoleEnv`) and the real robot's
(:class:`~cfpred.envs.peg_in_hole_real.PegInHoleRealEnv`) share them, so that data, GVFs and policies
move from one to the other.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from cfpred.sim import transforms
from cfpred.sim.kinematics import ARM_DOF

JOINT_BOUND_MARGIN = 0.25
"""rad by which the joints' observation bounds exceed their limits: MuJoCo's limits are soft."""


def action_space() -> spaces.Box:
    """``Box(-1, 1, (7,))``: joint velocities normalised by the env's ``max_joint_velocity``."""
    return spaces.Box(-1.0, 1.0, shape=(ARM_DOF,), dtype=np.float32)


def observation_space(joint_limits: np.ndarray, image_size: int, observe_image: bool) -> spaces.Dict:
    """The ``Dict`` of image (optional), joints, torques and prev_action (the env docstring's table)."""
    observation: dict[str, spaces.Space[Any]] = {
        "joints": spaces.Box(
            (joint_limits[:, 0] - JOINT_BOUND_MARGIN).astype(np.float32),
            (joint_limits[:, 1] + JOINT_BOUND_MARGIN).astype(np.float32),
            dtype=np.float32,
        ),
        "torques": spaces.Box(-np.inf, np.inf, shape=(ARM_DOF,), dtype=np.float32),
        "prev_action": spaces.Box(-1.0, 1.0, shape=(ARM_DOF,), dtype=np.float32),
    }
    if observe_image:
        observation = {"image": spaces.Box(0, 255, shape=(image_size, image_size, 3), dtype=np.uint8), **observation}
    return spaces.Dict(observation)


def draw_approach(
    rng: np.random.Generator,
    frame: np.ndarray,
    distance_range: tuple[float, float],
    tilt_max: float,
    yaw_range: tuple[float, float],
) -> np.ndarray:
    """A random start pose (4x4) around ``frame``: both envs' reset draw.

    The position lies ``distance_range`` from the frame's origin, 40 to 90 degrees above the horizontal in a
    random azimuth; the rotation is the frame's, yawed within ``yaw_range`` about its z axis and tilted up
    to ``tilt_max`` about a random horizontal axis. The simulator draws the peg tip around the hole entrance,
    the real robot the end-effector around the taught target. The draws' order is part of every dataset's
    reproducibility: distance, azimuth, elevation, tilt axis, yaw, tilt.
    """
    distance = rng.uniform(*distance_range)
    azimuth = rng.uniform(-np.pi, np.pi)
    elevation = rng.uniform(np.deg2rad(40.0), np.deg2rad(90.0))
    offset = distance * np.array(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
    )
    tilt_axis_angle = rng.uniform(-np.pi, np.pi)
    tilt_axis = np.array([np.cos(tilt_axis_angle), np.sin(tilt_axis_angle), 0.0])
    rotation = (
        frame[:3, :3]
        @ transforms.rotation_about_axis(np.array([0.0, 0.0, 1.0]), rng.uniform(*yaw_range))
        @ transforms.rotation_about_axis(tilt_axis, rng.uniform(0.0, tilt_max) + 1e-9)
    )
    return transforms.homogeneous(frame[:3, 3] + offset, rotation)


def clipped_action(action: Any) -> np.ndarray:
    """``action`` checked and clipped to the action box, float64 (7,).

    Raises:
        ValueError: complex values, a wrong shape or a non-finite value.
    """
    array = np.asarray(action)
    if np.iscomplexobj(array):
        raise ValueError(f"action must be real, got complex values {array.tolist()}")
    array = array.astype(np.float64)
    if array.shape != (ARM_DOF,):
        raise ValueError(f"action must have shape ({ARM_DOF},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return np.clip(array, -1.0, 1.0)
