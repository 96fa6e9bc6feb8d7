"""The safety monitor: command limits, and the readings that stop the arm."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.robot.driver import RobotReading
from cfpred.robot.safety import (
    JOINT_ACCELERATION_LIMITS,
    WALL_APPROACH_PERIODS,
    WALL_MARGIN,
    SafetyLimits,
    SafetyMonitor,
)
from cfpred.sim.robot import JOINT_VELOCITY_LIMITS

PERIOD = 1 / 30


def _reading(torques: np.ndarray | None = None, position: tuple[float, float, float] = (0.5, 0.0, 0.2)) -> RobotReading:
    pose = np.eye(4)
    pose[:3, 3] = position
    return RobotReading(np.zeros(7), np.zeros(7), np.zeros(7) if torques is None else torques, pose)


def test_commands_keep_the_velocity_and_acceleration_limits() -> None:
    monitor = SafetyMonitor(SafetyLimits(), PERIOD)
    step = JOINT_ACCELERATION_LIMITS * PERIOD
    first = monitor.limit(np.full(7, 10.0))
    np.testing.assert_allclose(first, step)  # one period's acceleration from rest
    for _ in range(100):
        command = monitor.limit(np.full(7, 10.0))
    np.testing.assert_allclose(command, JOINT_VELOCITY_LIMITS)  # then capped at the velocity limits
    reversed_command = monitor.limit(np.full(7, -10.0))
    np.testing.assert_allclose(reversed_command, JOINT_VELOCITY_LIMITS - step)
    monitor.reset()
    np.testing.assert_allclose(monitor.limit(np.zeros(7)), 0.0)


def test_small_commands_pass_unchanged() -> None:
    monitor = SafetyMonitor(SafetyLimits(), PERIOD)
    small = np.array([0.1, -0.1, 0.05, 0.0, 0.2, -0.2, 0.1])
    np.testing.assert_array_equal(monitor.limit(small), small)


def test_commands_that_would_cross_a_wall_of_the_box_lose_that_motion_and_keep_the_rest() -> None:
    from cfpred.sim.kinematics import PandaKinematics

    kinematics = PandaKinematics()
    joints = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    pose, jacobian = kinematics.ee_transform_and_jacobian(joints)
    position, linear = pose[:3, 3], jacobian[:3]
    # A box whose floor is 5 mm below the end-effector; the command drives it down at 30 cm/s and along x.
    limits = SafetyLimits(workspace_low=(0.0, -0.5, position[2] - 0.005), workspace_high=(1.0, 0.5, 1.0))
    monitor = SafetyMonitor(limits, PERIOD)
    wanted = np.linalg.pinv(linear) @ np.array([0.03, 0.0, -0.3])
    kept = monitor.keep_inside(wanted, position, linear)
    velocity = linear @ kept
    expected = -(0.005 - WALL_MARGIN) / (WALL_APPROACH_PERIODS * PERIOD)
    assert velocity[2] == pytest.approx(expected, rel=0.01)  # it slows down as it nears the floor
    assert velocity[0] == pytest.approx(0.03, rel=0.01) and abs(velocity[1]) < 1e-3  # the rest kept
    beyond = position - np.array([0.0, 0.0, 0.01])  # already 5 mm under the floor: no motion further down
    assert (linear @ monitor.keep_inside(wanted, beyond, linear))[2] >= -1e-6
    inside = np.linalg.pinv(linear) @ np.array([0.0, 0.0, 0.05])  # upwards, away from the floor: unchanged
    np.testing.assert_array_equal(monitor.keep_inside(inside, position, linear), inside)
    np.testing.assert_array_equal(monitor.limit(inside * 0 + 0.01), np.full(7, 0.01))  # without a pose: no box


def test_a_torque_over_its_threshold_or_a_pose_out_of_the_box_stops_the_arm() -> None:
    monitor = SafetyMonitor(SafetyLimits(), PERIOD)
    assert monitor.violation(_reading()) is None
    torques = np.zeros(7)
    torques[3] = -19.0  # joint 4's threshold is 18 Nm
    torque_stop = monitor.violation(_reading(torques))
    assert (torque_stop.kind, torque_stop.joint, torque_stop.ending) == ("torque", 4, "torque stop, joint 4")
    assert "joint 4" in torque_stop.message and "19.0 Nm" in torque_stop.message
    for position in ((0.5, 0.0, -0.01), (0.9, 0.0, 0.2)):
        box = monitor.violation(_reading(position=position))
        assert (box.kind, box.joint, box.ending) == ("workspace", None, "workspace stop")
        assert "workspace box" in box.message


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("max_joint_velocity", (3.0,) * 7, "Franka's limits"),
        ("max_joint_acceleration", (1.0,) * 6, "7 positive"),
        ("torque_thresholds", (float("nan"),) * 7, "7 positive"),
        ("workspace_low", (0.9, 0.0, 0.0), "low < high"),
        ("retract_height", -0.1, "retract_height"),
    ],
)
def test_bad_limits_are_refused(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SafetyLimits(**{field: value})
