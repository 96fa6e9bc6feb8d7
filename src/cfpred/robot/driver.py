"""What the real-robot env needs of a robot and a camera: two small interfaces, and their errors.

Two implementations of each: the MuJoCo scene (:mod:`cfpred.robot.simulated`), so that the real-robot
code runs end to end here on real physics, and the hardware (:mod:`cfpred.robot.franka`,
:mod:`cfpred.robot.cameras`, in the ``robot`` extra).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


@dataclasses.dataclass(frozen=True)
class RobotReading:
    """One reading of the arm's state.

    Attributes:
        joints: Joint angles (7,), rad.
        joint_velocities: Joint velocities (7,), rad/s.
        external_torques: Estimated external joint torques (7,), Nm (Franka's ``tau_ext_hat_filtered``).
        ee_pose: Base-frame 4x4 transform of the end-effector (Franka's TCP, the hand's flange + 0.1034 m).
        time: When the state was read (s), on the clock its camera stamps frames with (:attr:`Camera.frame_time`):
            ``time.monotonic`` on the Franka, the robot time on the simulated arm; None where not known.
    """

    joints: np.ndarray
    joint_velocities: np.ndarray
    external_torques: np.ndarray
    ee_pose: np.ndarray
    time: float | None = None


class RobotFault(RuntimeError):
    """The robot stopped on its own (a reflex, a lost connection); :meth:`RobotDriver.recover` may clear it."""


class CameraFault(RuntimeError):
    """The camera does not open or delivers no frame."""


class RobotDriver(Protocol):
    """A 7-joint arm commanded in joint velocities, one control period at a time."""

    @property
    def control_period(self) -> float:
        """Seconds one :meth:`command_joint_velocities` call holds its command (1/30 s: the paper's rate)."""
        ...

    def read(self) -> RobotReading:
        """The current state, without moving."""
        ...

    def command_joint_velocities(self, velocities: np.ndarray) -> RobotReading:
        """Holds joint velocities (7,), rad/s, for one control period; returns the state at its end.

        Raises:
            RobotFault: the robot stopped (a reflex); nothing else has moved it.
        """
        ...

    def move_to_joints(self, joints: np.ndarray) -> RobotReading:
        """Moves to a joint configuration (7,), rad, at a safe speed, and stops there (resets).

        Raises:
            RobotFault: the motion was stopped by a reflex.
        """
        ...

    def stop(self) -> RobotReading:
        """Brings the arm to rest now."""
        ...

    def recover(self) -> bool:
        """Clears a :class:`RobotFault`; whether the robot can move again."""
        ...

    def close(self) -> None:
        """Stops the arm and releases the connection; closing again does nothing."""
        ...


class Camera(Protocol):
    """A source of RGB frames: the eye-in-hand camera.

    Attributes:
        frame_time: When the last :meth:`frame` was captured (s), on the clock of the arm's readings
            (:attr:`RobotReading.time`), so that the env can refuse a frame older than the state it pairs it
            with; None where the camera cannot say (its frames are then taken as they come).
    """

    frame_time: float | None

    def frame(self) -> np.ndarray:
        """The newest frame, (height, width, 3) uint8 RGB."""
        ...

    def close(self) -> None:
        """Releases the device; closing again does nothing."""
        ...
