"""Position-based visual servoing (PBVS) toward the taught target, then straight insertion."""

from __future__ import annotations

from typing import Any

import numpy as np

from cfpred.controllers.base import Controller
from cfpred.controllers.distributions import BoxActionDistribution
from cfpred.sim import transforms
from cfpred.sim.kinematics import PandaKinematics, damped_pinv
from cfpred.sim.robot import JOINT_VELOCITY_LIMITS


class PBVSController(Controller):
    """Cartesian servoing on ``info["relative_pose"]``, mapped to joint velocities by a damped pseudo-inverse.

    The target is the end-effector pose at which the peg stands aligned at the hole entrance (in simulation
    the ground truth, as the paper's kinesthetically taught target on the real robot). The controller knows
    the robot's kinematic model and that the slot's axis is vertical in the base frame, nothing else:

    1. *Approach and align*: servo the end-effector to a hover pose ``hover_height`` above the target,
       lowering the hover height as the lateral error shrinks, while aligning orientation.
    2. *Insert*: once laterally within ``lateral_tolerance`` and rotationally within ``rotation_tolerance``,
       descend along the vertical at no more than ``insertion_speed``, still correcting lateral and
       rotational error.

    A null-space term keeps the elbow near Franka's ready posture. The commanded joint velocities are
    divided by the env's velocity scale and, if any exceeds 1, scaled down together (the direction of motion
    is kept). Gaussian noise of ``noise_std`` (normalised units, truncated to the box) is added for diverse
    data; its density is exact.

    Args:
        max_joint_velocity: The env's ``max_joint_velocity`` (rad/s per unit action).
        noise_std: Standard deviation of the action noise, > 0.
        gain: Proportional gain on position and orientation errors (1/s).
        max_linear_speed: Cap on the commanded end-effector speed (m/s).
        insertion_speed: Cap on the speed while inserting: slow enough that tracking lag of the heavy joints
            does not push the peg off the hole axis (m/s).
        max_angular_speed: Cap on the commanded angular speed (rad/s).
        hover_height: Height above the target at which to align (m).
        lateral_tolerance: Lateral error below which to insert (m).
        rotation_tolerance: Orientation error below which to insert (rad).
        insertion_depth: How far below the entrance to drive the target (m).
        damping: Damping of the pseudo-inverse.
        seed: Seed of the noise generator.
    """

    def __init__(
        self,
        max_joint_velocity: float = 1.0,
        noise_std: float = 0.01,
        gain: float = 5.0,
        max_linear_speed: float = 0.25,
        insertion_speed: float = 0.06,
        max_angular_speed: float = 1.0,
        hover_height: float = 0.03,
        lateral_tolerance: float = 0.001,
        rotation_tolerance: float = 0.03,
        insertion_depth: float = 0.035,
        damping: float = 0.02,
        seed: int | None = None,
    ) -> None:
        super().__init__(seed)
        if not noise_std > 0:
            raise ValueError(f"noise_std must be positive (the log-density needs a density), got {noise_std!r}")
        self.velocity_scale = np.minimum(max_joint_velocity, JOINT_VELOCITY_LIMITS)
        self.noise_std = noise_std
        self.gain = gain
        self.max_linear_speed = max_linear_speed
        self.insertion_speed = insertion_speed
        self.max_angular_speed = max_angular_speed
        self.hover_height = hover_height
        self.lateral_tolerance = lateral_tolerance
        self.rotation_tolerance = rotation_tolerance
        self.insertion_depth = insertion_depth
        self.damping = damping
        self.kinematics = PandaKinematics()

    def command(self, joints: np.ndarray, relative_pose: np.ndarray) -> np.ndarray:
        """Noise-free normalised joint-velocity command for the given joints and target relative pose."""
        ee, jacobian = self.kinematics.ee_transform_and_jacobian(joints)
        relative = transforms.homogeneous(relative_pose[:3], transforms.rotvec_to_rotation(relative_pose[3:]))
        goal = ee @ relative
        position_error = goal[:3, 3] - ee[:3, 3]
        rotation_error = transforms.rotation_to_rotvec(goal[:3, :3] @ ee[:3, :3].T)
        lateral = float(np.linalg.norm(position_error[:2]))
        height_above = -position_error[2]
        aligned = lateral < self.lateral_tolerance and np.linalg.norm(rotation_error) < self.rotation_tolerance
        inserting = aligned or (height_above < 0.0 and lateral < 2 * self.lateral_tolerance)
        if inserting:
            desired_height = -self.insertion_depth
        else:
            desired_height = self.hover_height * min(1.0, lateral / (5 * self.lateral_tolerance))
        velocity = self.gain * np.array([position_error[0], position_error[1], desired_height - height_above])
        angular = self.gain * rotation_error
        speed_cap = self.insertion_speed if inserting else self.max_linear_speed
        velocity *= min(1.0, speed_cap / max(float(np.linalg.norm(velocity)), 1e-12))
        angular *= min(1.0, self.max_angular_speed / max(float(np.linalg.norm(angular)), 1e-12))

        pinv = damped_pinv(jacobian, self.damping)
        nullspace = np.eye(jacobian.shape[1]) - pinv @ jacobian
        posture = 0.5 * (self.kinematics.ready_pose - joints)
        joint_velocity = pinv @ np.concatenate([velocity, angular]) + nullspace @ posture
        normalised = joint_velocity / self.velocity_scale
        return normalised / max(1.0, float(np.max(np.abs(normalised))))

    def action_distribution(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> BoxActionDistribution:
        """Truncated Gaussian around the servo command."""
        mean = self.command(np.asarray(observation["joints"], dtype=float), np.asarray(info["relative_pose"]))
        return BoxActionDistribution(mean, self.noise_std)
