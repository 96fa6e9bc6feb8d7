"""The Franka driver's real franky calls against franky-sim, a libfranka-protocol server with MuJoCo physics
on loopback (``tests/robot/franky_sim.py``). franky-sim models neither libfranka's collision reflex nor
the user stop: those stay with the stand-in (``test_franka_driver.py``)."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cfpred.robot.abort import AT_REST, AbortKey, RunAborted, arm_speed, check_abort
from cfpred.robot.driver import RobotFault
from cfpred.robot.franka import EE_POSE_TOLERANCE, MOTION_TIMEOUT, REALTIME_VARIABLE, FrankaPanda
from cfpred.robot.franky_sim import FrankySim, running_server
from cfpred.sim.kinematics import PandaKinematics
from cfpred.sim.world import CONTROL_DT

franky = pytest.importorskip("franky")

# A start near cfpred's ready pose, inside franky-sim's FR3 joint limits.
HOME = np.array([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785])
# Commands for the shoulder, elbow and wrist pitch: franky-sim's joint 7 saturates its 12 Nm at 0.05 rad/s and
# lags its command by about 0.1 rad/s.
VELOCITIES = np.array([0.1, 0.0, 0.0, 0.1, 0.0, -0.1, 0.0])


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FrankySim]:
    with running_server(tmp_path_factory.mktemp("franky-sim")) as running:
        yield running


@pytest.fixture
def driver(server: FrankySim, monkeypatch: pytest.MonkeyPatch) -> Iterator[FrankaPanda]:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")  # this machine has no real-time kernel
    robot = FrankaPanda(server.host)
    robot.move_to_joints(HOME)
    yield robot
    robot.close()


def _velocity_steps(driver: FrankaPanda, velocities: np.ndarray, steps: int) -> None:
    for _ in range(steps):
        driver.command_joint_velocities(velocities)


def test_a_reading_is_the_arms_state_and_its_pose_is_cfpreds_tcp(driver: FrankaPanda) -> None:
    before = time.monotonic()
    reading = driver.read()
    assert before <= reading.time <= time.monotonic()  # the cameras' clock: the env pairs frames by it
    np.testing.assert_allclose(reading.joints, HOME, atol=0.02)
    # franky-sim's FR3 model puts the TCP 2 mm from cfpred's Panda kinematics here: within the driver's check.
    expected = PandaKinematics().ee_transform(reading.joints)
    np.testing.assert_allclose(reading.ee_pose[:3, 3], expected[:3, 3], atol=EE_POSE_TOLERANCE)
    np.testing.assert_allclose(reading.ee_pose[:3, :3], expected[:3, :3], atol=0.01)
    assert reading.joint_velocities.shape == reading.external_torques.shape == (7,)


def test_the_tare_takes_the_servers_gravity_torques_out_of_the_estimate(server: FrankySim, monkeypatch) -> None:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    untared = FrankaPanda(server.host, tare_torques=False)
    try:
        untared.move_to_joints(HOME)
        raw = untared.read().external_torques
    finally:
        untared.close()
    tared = FrankaPanda(server.host)
    try:
        tared.move_to_joints(HOME)
        at_rest = tared.read().external_torques
    finally:
        tared.close()
    assert np.max(np.abs(raw)) > 10  # franky-sim's tau_ext is the applied torque, gravity included
    assert np.max(np.abs(at_rest)) < 1.0


def test_thirty_velocity_steps_move_the_arm_for_one_second(driver: FrankaPanda) -> None:
    before = driver.read().joints
    _velocity_steps(driver, VELOCITIES, 30)
    moved = driver.stop().joints - before
    # 30 periods of 1/30 s: the commanded joints move that way, by up to the commanded second (less when a
    # loaded machine makes periods late and the arm waits for the next command, 57 % seen in CI).
    commanded = VELOCITIES != 0
    share = moved[commanded] / (VELOCITIES[commanded] * 30 * CONTROL_DT)
    assert np.all((share > 0.3) & (share < 1.3)), share
    np.testing.assert_allclose(moved[~commanded], 0.0, atol=0.01)
    assert driver.elapsed > 1.0


def test_a_stop_leaves_the_arm_at_rest_and_ready_for_a_joint_move(driver: FrankaPanda) -> None:
    # franky's Robot.stop() here raised InvalidMotionTypeException at the next JointMotion (issue 26, defect 1).
    _velocity_steps(driver, VELOCITIES, 30)
    reading = driver.stop()
    assert np.max(np.abs(reading.joint_velocities)) < 0.05
    lifted = driver.move_to_joints(HOME)
    np.testing.assert_allclose(lifted.joints, HOME, atol=0.02)
    _velocity_steps(driver, -VELOCITIES / 2, 3)  # and velocity commands after the joint move


def test_the_abort_key_brings_the_arm_to_rest_and_leaves_it_ready_for_a_joint_move(
    driver: FrankaPanda, capsys: pytest.CaptureFixture[str]
) -> None:
    _velocity_steps(driver, VELOCITIES, 10)
    with AbortKey():
        signal.raise_signal(signal.SIGINT)  # the operator's Ctrl+C mid-motion
        with pytest.raises(RunAborted, match="the arm is at rest"):
            check_abort(driver)
    assert arm_speed(driver) < AT_REST
    np.testing.assert_allclose(driver.move_to_joints(HOME).joints, HOME, atol=0.02)


def test_a_reset_move_while_a_velocity_command_still_runs(driver: FrankaPanda) -> None:
    _velocity_steps(driver, VELOCITIES, 5)  # the last command holds for two more periods
    np.testing.assert_allclose(driver.move_to_joints(HOME).joints, HOME, atol=0.02)


def test_stops_back_to_back_and_a_stop_at_rest_are_harmless(driver: FrankaPanda) -> None:
    driver.stop()
    driver.stop()
    _velocity_steps(driver, VELOCITIES / 2, 3)
    assert driver.recover()


def test_a_move_past_its_timeout_is_stopped_twice_and_the_arm_moves_again_after(driver: FrankaPanda) -> None:
    driver.motion_timeout = 0.3  # a reset move of 0.5 rad per joint takes seconds at the reset dynamics
    with pytest.raises(RobotFault, match="the reset move stalled twice: it was still running after 0.3 s"):
        driver.move_to_joints(HOME + 0.5)
    assert driver.stalled_motions == 2 and driver.recover()
    driver.motion_timeout = MOTION_TIMEOUT
    np.testing.assert_allclose(driver.move_to_joints(HOME).joints, HOME, atol=0.02)


def test_close_twice_and_commands_after_a_close_of_another_driver(server: FrankySim, monkeypatch) -> None:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    first = FrankaPanda(server.host)
    first.command_joint_velocities(np.zeros(7))
    first.close()
    first.close()
    second = FrankaPanda(server.host)
    try:
        second.move_to_joints(HOME)
    finally:
        second.close()


def test_without_a_real_time_kernel_the_error_says_how_to_opt_out(server: FrankySim, monkeypatch) -> None:
    monkeypatch.delenv(REALTIME_VARIABLE, raising=False)
    with pytest.raises(RobotFault, match=f"real-time kernel.*{REALTIME_VARIABLE}=ignore"):
        FrankaPanda(server.host)
    monkeypatch.setenv(REALTIME_VARIABLE, "sometimes")
    with pytest.raises(ValueError, match="'enforce' or 'ignore'"):
        FrankaPanda(server.host)


def test_an_address_where_no_robot_answers_is_a_one_line_fault(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    with pytest.raises(RobotFault, match=r"no Franka takes commands at 127\.0\.0\.254: .*FCI") as caught:
        FrankaPanda("127.0.0.254")
    assert "\n" not in str(caught.value)


def test_a_server_that_dies_mid_episode_is_a_fault_and_close_still_returns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    with running_server(tmp_path) as doomed:
        robot = FrankaPanda(doomed.host)
        _velocity_steps(robot, VELOCITIES / 2, 3)
        doomed.kill()
        with pytest.raises(RobotFault):
            _velocity_steps(robot, VELOCITIES / 2, 60)  # libfranka notices within its timeout
        assert not robot.recover()
        # libfranka's TCP layer then raised RuntimeError("Net Exception"), a traceback in 3 of 12 server kills
        # of the fault suite, from the stop, the reading and the move of the reset that followed.
        for call in (robot.stop, robot.read, lambda: robot.move_to_joints(HOME)):
            with pytest.raises(RobotFault):
                call()
        robot.close()


def test_the_hand_opens_and_grasps_a_peg_of_its_width(server: FrankySim) -> None:
    from cfpred.robot.gripper import GRASP_EPSILON, FrankaGripper

    gripper = FrankaGripper(server.host, 0.02)
    try:
        gripper.open()
        assert gripper.finger_width > 0.07
        assert gripper.grasp() and abs(gripper.finger_width - 0.02) < GRASP_EPSILON
    finally:
        gripper.close()  # franky-sim serves one gripper client at a time
    with pytest.raises(RobotFault, match="was closed: it cannot open"):
        gripper.open()


def test_a_grasp_change_on_the_franka_cell_feeds_the_peg_to_the_open_hand(driver: FrankaPanda, server) -> None:
    """The arm held, the hand opens, the operator is asked to feed the peg at the drawn grasp, the hand closes
    on it; a grasp in a wrong width is refused before anything moves."""
    from cfpred.robot.cells import FrankaCell, open_cell
    from cfpred.robot.gripper import FrankaGripper
    from cfpred.robot.workcell import MirroredCamera

    asked: list[str] = []
    gripper = FrankaGripper(server.host, 0.02)
    cell = FrankaCell(driver, MirroredCamera(driver, 32), ask=asked.append, gripper=gripper)
    try:
        grasp = cell.regrasp(np.random.default_rng(0))
        assert asked == [grasp.feeding_instruction()] and "between the open fingers" in asked[0]
        assert abs(gripper.finger_width - 0.02) < 0.005 and cell.grasp == grasp
        cell.nominal_grasp()
        assert "where it was taught" in asked[-1] and len(asked) == 2
    finally:
        gripper.close()
    with pytest.raises(ValueError, match="the peg's width must lie between 0 and the hand's opening"):
        FrankaGripper(server.host, 0.2)
    with pytest.raises(ValueError, match="the peg's width must lie between 0 and the hand's opening"):
        open_cell("simulated", grasp_width=0.2)  # the simulated workcell's fingers are the same hand's
