"""Safety between a policy and a real arm: command limits, a workspace box and a contact-torque stop.

:class:`SafetyMonitor` shapes every joint-velocity command before it reaches the driver (velocity limits,
no motion across a wall of the workspace box, the acceleration limit) and judges every reading after it
(the end-effector inside the workspace box, the external torques under their thresholds). The real-robot
env stops and retracts on a violation and ends the episode; the same code runs on the simulated driver, so
that the protocol in simulation meets the limits a real arm would.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from cfpred.robot.driver import RobotReading
from cfpred.sim.kinematics import damped_pinv
from cfpred.sim.robot import JOINT_VELOCITY_LIMITS

# Franka Control Interface specification ("Robot and interface specifications"): joint acceleration limits.
JOINT_ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
# libfranka's examples (examples_common.cpp, setDefaultBehavior): upper collision torque thresholds (Nm).
DEFAULT_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
WALL_APPROACH_PERIODS = 3.0
"""The end-effector may move towards a wall of the workspace box at most its distance to it over this many
control periods: one would reach the wall at full speed, with no room to brake."""
WALL_MARGIN = 0.002
"""m: the clipped commands stop the end-effector this far inside the box, so that the joints' tracking
error (a fraction of a millimetre on the simulated workcell) does not carry it through a wall."""


def _vector(name: str, value: tuple[float, ...] | np.ndarray, upper: np.ndarray | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (7,) or not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise ValueError(f"{name} must be 7 positive finite numbers, got {value!r}")
    if upper is not None and np.any(array > upper):
        raise ValueError(f"{name} must not exceed Franka's limits {upper.tolist()}, got {array.tolist()}")
    return array


@dataclasses.dataclass(frozen=True)
class SafetyLimits:
    """What a command and a reading may be.

    Attributes:
        max_joint_velocity: Per joint (rad/s); at most Franka's limits.
        max_joint_acceleration: Per joint (rad/s^2) between two commands; at most Franka's limits.
        workspace_low: Lowest end-effector position (x, y, z) in the base frame (m).
        workspace_high: Highest end-effector position (x, y, z) in the base frame (m).
        torque_thresholds: External joint torques (Nm, one per joint) above which the arm stops and retracts.
            The default is libfranka's example thresholds; ``cfpred robot safety-study`` measures what
            thresholds cost PBVS.
        retract_height: How far the end-effector lifts after a stop (m).
    """

    max_joint_velocity: tuple[float, ...] = tuple(JOINT_VELOCITY_LIMITS.tolist())
    max_joint_acceleration: tuple[float, ...] = tuple(JOINT_ACCELERATION_LIMITS.tolist())
    # The table top is at z = 0; the slot's reach and the arm's start poses lie well inside.
    workspace_low: tuple[float, float, float] = (0.25, -0.4, 0.0)
    workspace_high: tuple[float, float, float] = (0.8, 0.4, 0.6)
    torque_thresholds: tuple[float, ...] = DEFAULT_TORQUE_THRESHOLDS
    retract_height: float = 0.05

    def __post_init__(self) -> None:
        _vector("max_joint_velocity", self.max_joint_velocity, JOINT_VELOCITY_LIMITS)
        _vector("max_joint_acceleration", self.max_joint_acceleration, JOINT_ACCELERATION_LIMITS)
        _vector("torque_thresholds", self.torque_thresholds)
        low, high = np.asarray(self.workspace_low, float), np.asarray(self.workspace_high, float)
        if low.shape != (3,) or high.shape != (3,) or not np.all(np.isfinite(low) & np.isfinite(high) & (low < high)):
            raise ValueError(
                f"the workspace box must be finite (x, y, z) corners with low < high, got {self.workspace_low} "
                f"and {self.workspace_high}"
            )
        if not (np.isfinite(self.retract_height) and 0 <= self.retract_height <= 0.2):
            raise ValueError(f"retract_height must be in [0, 0.2] m, got {self.retract_height!r}")

    @classmethod
    def with_torque_thresholds(cls, thresholds: Sequence[float] | None) -> SafetyLimits:
        """The default limits with the torque stop at ``thresholds`` (Nm, 7); None keeps libfranka's values.

        Raises:
            ValueError: not 7 positive finite numbers.
        """
        return cls() if thresholds is None else cls(torque_thresholds=tuple(float(t) for t in thresholds))


class Violation(NamedTuple):
    """Why a reading must stop the arm.

    Attributes:
        kind: ``"torque"`` (an external joint torque over its threshold) or ``"workspace"`` (the end-effector
            left the workspace box).
        joint: The joint (1 to 7) of a torque stop, the one furthest over its threshold; None otherwise.
        message: The reason in words, with the reading's numbers.
    """

    kind: str
    joint: int | None
    message: str

    @property
    def ending(self) -> str:
        """A short name of this stop as an episode's end (``"torque stop, joint 2"``, ``"workspace stop"``)."""
        return f"torque stop, joint {self.joint}" if self.kind == "torque" else "workspace stop"


class SafetyMonitor:
    """Limits commands and judges readings against :class:`SafetyLimits`.

    Args:
        limits: The limits.
        control_period: Seconds between two commands (for the acceleration limit).
    """

    def __init__(self, limits: SafetyLimits, control_period: float) -> None:
        self.limits = limits
        self._max_velocity = np.asarray(limits.max_joint_velocity)
        self._max_change = np.asarray(limits.max_joint_acceleration) * control_period
        self._thresholds = np.asarray(limits.torque_thresholds)
        self._low, self._high = np.asarray(limits.workspace_low), np.asarray(limits.workspace_high)
        self._period = control_period
        self._last_command = np.zeros(7)

    def reset(self) -> None:
        """Forgets the last command: the arm is at rest."""
        self._last_command = np.zeros(7)

    def limit(
        self,
        velocities: np.ndarray,
        position: np.ndarray | None = None,
        linear_jacobian: np.ndarray | None = None,
    ) -> np.ndarray:
        """The command to send for ``velocities`` (rad/s): clipped to the velocity limits; with the
        end-effector's ``position`` (m, base frame) and ``linear_jacobian`` (3 x 7) at the current joints, its
        motion across a wall of the workspace box taken out (:meth:`keep_inside`); then moved at most one
        period's acceleration away from the last command sent."""
        wanted = np.clip(velocities, -self._max_velocity, self._max_velocity)
        if position is not None and linear_jacobian is not None:
            wanted = self.keep_inside(wanted, np.asarray(position, float), np.asarray(linear_jacobian, float))
        change = np.clip(wanted - self._last_command, -self._max_change, self._max_change)
        self._last_command = self._last_command + change
        return self._last_command.copy()

    def keep_inside(self, velocities: np.ndarray, position: np.ndarray, linear_jacobian: np.ndarray) -> np.ndarray:
        """``velocities`` less the joint motion that would carry the end-effector towards a wall of the
        workspace box faster than it can stop before it (as SERL clips its commands to its box before sending
        them).

        The end-effector's velocity towards each wall is capped at its distance to :data:`WALL_MARGIN` inside
        the wall over :data:`WALL_APPROACH_PERIODS` control periods (so it slows as it nears the wall and
        stops short of it; beyond that only motion back inwards is left), and the excess is removed through the damped
        pseudo-inverse of the linear Jacobian, so that the motion along the other axes is kept. The box check
        of :meth:`violation` stays, for what the joints' dynamics and the acceleration limit leave.
        """
        cartesian = linear_jacobian @ velocities
        horizon = WALL_APPROACH_PERIODS * self._period
        highest = (self._high - WALL_MARGIN - position) / horizon
        lowest = (self._low + WALL_MARGIN - position) / horizon
        excess = cartesian - np.clip(cartesian, np.minimum(lowest, 0.0), np.maximum(highest, 0.0))
        if not np.any(excess):
            return velocities
        return velocities - damped_pinv(linear_jacobian, 1e-3) @ excess

    def violation(self, reading: RobotReading) -> Violation | None:
        """Why ``reading`` must stop the arm, or None when it is within the limits."""
        over = np.abs(reading.external_torques) > self._thresholds
        if over.any():
            joint = int(np.argmax(np.abs(reading.external_torques) / self._thresholds))
            message = (
                f"external torque {reading.external_torques[joint]:.1f} Nm on joint {joint + 1} over its "
                f"threshold {self._thresholds[joint]:.1f} Nm"
            )
            return Violation("torque", joint + 1, message)
        position = reading.ee_pose[:3, 3]
        if np.any(position < self._low) or np.any(position > self._high):
            message = (
                f"end-effector at {np.round(position, 3).tolist()} m left the workspace box "
                f"{self._low.tolist()} to {self._high.tolist()}"
            )
            return Violation("workspace", None, message)
        return None
