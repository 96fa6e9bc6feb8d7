"""The Franka driver's own logic against a stand-in for franky at that one boundary: unit conversions, rate
keeping, and the errors franky-sim does not model (a reflex, the user stop, a server of another version,
Desk's end-effector setting). The hardware test runs only when ``CFPRED_ROBOT_IP`` names a robot."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cfpred.robot.driver import RobotFault
from cfpred.robot.franka import (
    HOLD_MARGIN,
    MOTION_TIMEOUT,
    REALTIME_VARIABLE,
    RESET_DYNAMICS,
    FrankaPanda,
    Payload,
)
from cfpred.sim.world import CONTROL_DT
from tests.robot.franky_standin import STANDIN_JOINTS, StandInRobot, standin_franky


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds >= 0
        self.now += seconds


def _driver(clock: _Clock | None = None, tare_torques: bool = True) -> tuple[FrankaPanda, StandInRobot, _Clock]:
    clock = clock or _Clock()
    driver = FrankaPanda(
        "172.16.0.2", tare_torques=tare_torques, franky_module=standin_franky(), clock=clock, sleep=clock.sleep
    )
    return driver, driver._robot, clock


def test_a_reading_converts_franky_state_to_arrays() -> None:
    driver, robot, _ = _driver()
    reading = driver.read()
    np.testing.assert_allclose(reading.joints, STANDIN_JOINTS)
    assert reading.joint_velocities.shape == reading.external_torques.shape == (7,)
    np.testing.assert_array_equal(reading.external_torques, np.arange(7.0))
    np.testing.assert_array_equal(reading.ee_pose, robot.state.O_T_EE.matrix)
    assert robot.collision_behavior is not None
    assert robot.load == (Payload().mass, list(Payload().centre_of_mass), list(Payload().inertia))


def test_commands_are_held_past_one_period_and_the_rate_is_kept() -> None:
    driver, robot, clock = _driver()
    start = clock.now
    for i in range(10):
        clock.now += 0.005  # the policy and the camera take 5 ms of each period
        driver.command_joint_velocities(np.full(7, 0.1 * i))
    # The first period starts when the first command goes out; each then ends on the schedule.
    assert clock.now - start == pytest.approx(0.005 + 10 * CONTROL_DT)
    motion, asynchronous = robot.moves[-1]
    assert asynchronous and motion.duration == round(HOLD_MARGIN * CONTROL_DT * 1000)
    np.testing.assert_allclose(motion.target, 0.9)
    assert driver.overruns == 0
    assert driver.periods == 9 and driver.periods / driver.period_seconds == pytest.approx(30, rel=0.02)


def test_a_late_period_is_counted_and_the_schedule_restarts() -> None:
    driver, _, clock = _driver()
    driver.command_joint_velocities(np.zeros(7))
    clock.now += 0.2  # a 200 ms stall
    driver.command_joint_velocities(np.zeros(7))
    assert driver.overruns == 1
    before = clock.now
    driver.command_joint_velocities(np.zeros(7))
    assert clock.now - before == pytest.approx(CONTROL_DT)


def test_robot_time_runs_through_a_motion_whatever_the_learner_takes_between_commands() -> None:
    """The arm's time from a motion's first command to its last, at least a period per command: a learner
    that takes 1 to 2 periods between commands (no sleep left) or stalls does not shorten it."""
    driver, _, clock = _driver()
    driver.command_joint_velocities(np.zeros(7))
    assert driver.elapsed == pytest.approx(CONTROL_DT)
    for pause in (0.005, 1.5 * CONTROL_DT, 0.2):  # within a period, past it (no sleep left), a stall
        before, start = driver.elapsed, clock.now
        clock.now += pause
        driver.command_joint_velocities(np.zeros(7))
        assert driver.elapsed - before == pytest.approx(clock.now - start)
        assert clock.now - start >= CONTROL_DT - 1e-9  # never less than a period a command
    driver.stop()
    clock.now += 5.0  # the arm at rest (a grasp change, a reset): not its time
    before = driver.elapsed
    driver.command_joint_velocities(np.zeros(7))  # a new motion counts from its first command
    assert driver.elapsed - before == pytest.approx(CONTROL_DT)


def test_a_reflex_becomes_a_fault_that_recover_clears() -> None:
    driver, robot, _ = _driver()
    robot.fail_next_poll = True
    with pytest.raises(RobotFault, match="reflex"):
        driver.command_joint_velocities(np.zeros(7))
    assert driver.recover() and robot.recoveries == 1
    driver.command_joint_velocities(np.zeros(7))


def test_a_reset_move_is_a_slow_joint_motion_waited_for_with_a_timeout() -> None:
    driver, robot, _ = _driver()
    driver.move_to_joints(np.zeros(7))
    motion, _ = robot.moves[-1]
    assert motion.relative_dynamics_factor == RESET_DYNAMICS
    assert robot.joins[-1] == MOTION_TIMEOUT


def test_a_stalled_motion_is_stopped_recovered_and_run_again_once() -> None:
    driver, robot, _ = _driver()
    robot.stalls = 1  # the reset's first motion, its stop motion
    driver.move_to_joints(np.zeros(7))
    assert driver.stalled_motions == 1 and robot.recoveries == 1
    assert [type(motion).__name__ for motion, _ in robot.moves] == ["_StopMotion", "_StopMotion", "_Motion"]
    robot.stalls = 2
    with pytest.raises(RobotFault, match="the stop stalled twice: it was still running after 60 s and was stopped"):
        driver.move_to_joints(np.zeros(7))
    assert driver.stalled_motions == 3


def test_a_motion_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError, match="motion_timeout must be a positive number of seconds, got 0"):
        FrankaPanda("172.16.0.2", motion_timeout=0, franky_module=standin_franky())


def test_a_robot_that_does_not_answer_is_a_clear_fault(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(StandInRobot, "refuse_connection", standin_franky().NetworkException)
    with pytest.raises(RobotFault, match="172.16.0.2.*FCI activated in Desk"):
        _driver()


def test_a_server_of_another_version_says_which_wheel_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(StandInRobot, "refuse_connection", standin_franky().IncompatibleVersionException)
    with pytest.raises(RobotFault, match="server version.*a Panda needs franky's wheel"):
        _driver()


def test_the_real_time_kernel_is_enforced_unless_the_variable_opts_out(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(REALTIME_VARIABLE, raising=False)
    _, robot, _ = _driver()
    assert robot.realtime_config.name == "Enforce"
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    _, robot, _ = _driver()
    assert robot.realtime_config.name == "Ignore"


def test_an_end_effector_other_than_the_hand_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(StandInRobot, "ee_offset", 0.02)
    with pytest.raises(RobotFault, match="20 mm from the Franka Hand's TCP: set the end effector"):
        _driver()


def test_under_the_user_stop_recovery_says_no_instead_of_raising() -> None:
    driver, robot, _ = _driver()
    robot.user_stop = True
    assert driver.recover() is False
    with pytest.raises(RobotFault, match="User stop"):
        driver.stop()
    driver.close()  # and closing a stopped robot is quiet
    driver.close()


def test_stops_and_resets_decelerate_the_velocity_motion_first() -> None:
    driver, robot, _ = _driver()
    driver.command_joint_velocities(np.zeros(7))
    driver.move_to_joints(np.zeros(7))
    kinds = [type(motion).__name__ for motion, _ in robot.moves]
    assert kinds == ["_Motion", "_StopMotion", "_Motion"]
    assert robot.joins == [MOTION_TIMEOUT] * 2  # the stop motion and the reset move are waited for


def test_a_joint_move_tares_the_torque_estimate() -> None:
    driver, robot, _ = _driver()
    driver.move_to_joints(np.zeros(7))
    np.testing.assert_array_equal(driver.read().external_torques, np.zeros(7))
    robot.state.tau_ext_hat_filtered = np.full((7, 1), 10.0)
    np.testing.assert_allclose(driver.read().external_torques, 10.0 - np.arange(7.0))


@pytest.mark.skipif("CFPRED_ROBOT_IP" not in os.environ, reason="needs a Franka: set CFPRED_ROBOT_IP")
def test_the_real_robot_reads_a_plausible_state() -> None:
    driver = FrankaPanda(os.environ["CFPRED_ROBOT_IP"])
    try:
        reading = driver.read()
    finally:
        driver.close()
    assert reading.joints.shape == (7,) and np.all(np.abs(reading.joints) < 3.1)
    np.testing.assert_allclose(reading.ee_pose[3], [0, 0, 0, 1])
