"""The real-robot env end to end on the simulated workcell (real MuJoCo physics and renderer): the taught
target's cumulant, resets, safety stops, reflexes, torque noise, and success from two classifiers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
from cfpred.representations.model import RepresentationError
from cfpred.representations.success_classifiers import ClassifierPair
from cfpred.rl.wrappers import StopPenaltyWrapper
from cfpred.robot.driver import CameraFault, RobotFault
from cfpred.robot.safety import SafetyLimits
from cfpred.robot.simulated import SimulatedPanda, TorqueNoise
from cfpred.robot.target import TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell
from tests.robot.classifiers import constant_classifier


class _GroundTruth:
    """Success as the simulator knows it (a detector for tests of everything but the classifiers)."""

    image_size = 84

    def __init__(self, workcell: SimulatedWorkcell) -> None:
        self.workcell = workcell

    def __call__(self, image: np.ndarray, reading: object) -> bool:
        return self.workcell.is_success()


@pytest.fixture
def workcell() -> SimulatedWorkcell:
    cell = SimulatedWorkcell(seed=0)
    yield cell
    cell.close()


def _env(workcell: SimulatedWorkcell, **kwargs) -> PegInHoleRealEnv:
    return PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _GroundTruth(workcell), **kwargs)


def _move_ee(env: PegInHoleRealEnv, observation: dict, twist: np.ndarray) -> np.ndarray:
    """The action that moves the end-effector at ``twist`` (base frame), by the robot's own Jacobian."""
    _, jacobian = env.kinematics.ee_transform_and_jacobian(observation["joints"].astype(np.float64))
    return np.clip(np.linalg.pinv(jacobian) @ twist, -1, 1)


def _push_down_until_truncated(env: PegInHoleRealEnv) -> tuple[bool, dict]:
    """Drives the end-effector down at 0.5 m/s from seed 1's start until the episode truncates (100 steps at
    most); whether it did, and the last info."""
    observation, _ = env.reset(seed=1)
    for _ in range(100):
        observation, _, _, truncated, info = env.step(_move_ee(env, observation, np.array([0, 0, -0.5, 0, 0, 0])))
        if truncated:
            break
    return truncated, info


def test_the_cumulant_from_the_taught_target_is_the_simulators_relative_pose(workcell: SimulatedWorkcell) -> None:
    """Equal within the teaching's precision (the simulated hand-guiding stops within 0.1 mm and 1 mrad)."""
    env = _env(workcell)
    rng = np.random.default_rng(0)
    for seed in range(3):
        observation, info = env.reset(seed=seed)
        np.testing.assert_allclose(info["relative_pose"], workcell.world.ground_truth()["relative_pose"], atol=1e-3)
        for _ in range(5):
            # Seeded, and a third of full speed: a full-speed draw may trip a safety stop, which ends the episode.
            observation, _, _, _, info = env.step(rng.uniform(-0.3, 0.3, size=7).astype(np.float32))
        np.testing.assert_allclose(info["relative_pose"], workcell.world.ground_truth()["relative_pose"], atol=1e-3)
    assert observation["image"].shape == (84, 84, 3) and observation["image"].std() > 0


def test_resets_start_around_the_target_and_repeat_with_the_seed(workcell: SimulatedWorkcell) -> None:
    env = _env(workcell, start_distance_range=(0.05, 0.2))
    starts = []
    for seed in (4, 5, 4):
        observation, info = env.reset(seed=seed)
        assert 0.05 - 1e-3 <= np.linalg.norm(info["relative_pose"][:3]) <= 0.2 + 1e-3
        assert not info["is_success"] and info["safety_stop"] is None
        starts.append(observation["joints"])
    np.testing.assert_array_equal(starts[0], starts[2])
    assert not np.array_equal(starts[0], starts[1])


def test_pushing_into_the_slot_stops_the_arm_lifts_it_and_truncates(workcell: SimulatedWorkcell) -> None:
    env = _env(workcell)
    observation, _ = env.reset(seed=1)
    for _ in range(100):
        action = _move_ee(env, observation, np.array([0, 0, -0.5, 0, 0, 0]))
        observation, _, terminated, truncated, info = env.step(action)
        if truncated:
            break
    assert truncated and not terminated and "external torque" in info["safety_stop"]
    joint = info["safety_stop"].split("on joint ")[1].split()[0]
    assert info["ended_by"] == f"torque stop, joint {joint}"
    assert not np.any(np.abs(observation["torques"]) > 20.0)  # lifted clear of the contact
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(7))
    env.reset()


def test_a_penalised_stop_ends_the_episode_as_a_terminal_failure(workcell: SimulatedWorkcell) -> None:
    """The same push as above through ``StopPenaltyWrapper``: reward -penalty and terminated, not truncated;
    the steps before it keep the env's own reward."""
    env = StopPenaltyWrapper(_env(workcell), penalty=10.0)
    observation, _ = env.reset(seed=1)
    rewards = []
    for _ in range(100):
        action = _move_ee(env.unwrapped, observation, np.array([0, 0, -0.5, 0, 0, 0]))
        observation, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            break
    assert terminated and not truncated and info["ended_by"].startswith("torque stop")
    assert rewards[-1] == -10.0 and set(rewards[:-1]) == {0.0} and len(rewards) > 1
    assert not info["is_success"]


def test_a_command_towards_a_wall_of_the_workspace_box_is_clipped_before_it_is_sent(
    workcell: SimulatedWorkcell,
) -> None:
    # The box's floor 3 cm under seed 1's start, clear of the slot: pushing down meets the floor, not the slot.
    env = _env(workcell)
    observation, _ = env.reset(seed=1)
    floor = workcell.driver.read().ee_pose[2, 3] - 0.03
    limits = SafetyLimits(workspace_low=(0.25, -0.4, floor))
    env = _env(workcell, safety=limits)
    observation, _ = env.reset(seed=1)
    heights = []
    for _ in range(30):
        observation, _, _, truncated, info = env.step(_move_ee(env, observation, np.array([0.1, 0, -0.5, 0, 0, 0])))
        assert not truncated, info["ended_by"]  # no workspace stop: the command never carried it through
        heights.append(workcell.driver.read().ee_pose[2, 3])
    assert min(heights) > floor - 0.002 and heights[-1] < floor + 0.005  # it went down to the floor and stayed


def test_a_reflex_is_a_fault_and_the_next_episode_starts_after_recovery() -> None:
    cell = SimulatedWorkcell(seed=0)
    cell.driver = SimulatedPanda(cell.world, reflex_torques=np.full(7, 5.0))  # a reflex below cfpred's thresholds
    env = _env(cell)
    truncated, info = _push_down_until_truncated(env)
    assert truncated and "reflex" in info["robot_fault"] and info["ended_by"] == "reflex"
    _, info = env.reset()
    assert info["robot_fault"] is None and info["ended_by"] is None
    cell.close()


class _UserStopPanda(SimulatedPanda):
    """The simulated arm with its user stop pressed after a reflex: recovery fails, and it cannot move."""

    def recover(self) -> bool:
        return False if self._faulted else super().recover()

    def stop(self):
        if self._faulted:
            raise RobotFault("the robot could not stop under control: User stop pressed!")
        return super().stop()


def test_under_the_user_stop_an_episode_ends_and_reset_says_what_to_check() -> None:
    # Franka's recover_from_errors raised CommandException under the user stop, and step() crashed (issue 26).
    cell = SimulatedWorkcell(seed=0)
    cell.driver = _UserStopPanda(cell.world, reflex_torques=np.full(7, 5.0))
    env = _env(cell)
    truncated, info = _push_down_until_truncated(env)
    assert truncated and info["ended_by"] == "reflex"
    with pytest.raises(RobotFault, match="user stop"):
        env.reset()
    cell.close()


def test_a_faulted_simulated_robot_refuses_commands_until_recovered(workcell: SimulatedWorkcell) -> None:
    driver = SimulatedPanda(workcell.world, reflex_torques=np.zeros(7))
    workcell.world.place_arm(workcell.world.arm.ready_pose)
    workcell.guide_to_target()
    with pytest.raises(RobotFault):  # any contact at all is over a zero limit: the peg rests at the hole
        for _ in range(30):
            driver.command_joint_velocities(np.array([0, 0.3, 0, 0, 0, 0, 0]))
    with pytest.raises(RobotFault, match="recover"):
        driver.command_joint_velocities(np.zeros(7))
    assert driver.recover()
    driver.command_joint_velocities(np.zeros(7))


class _StaleCamera:
    """The workcell's camera handing back its first frame, with that frame's time, on the next ``stale`` reads
    (a camera that dropped frames or a queue that hands back an old one), then fresh frames again."""

    def __init__(self, camera) -> None:
        self.camera, self.stale, self.reads = camera, 0, 0
        self.frame_time: float | None = None
        self._first: tuple[np.ndarray, float | None] | None = None

    def frame(self) -> np.ndarray:
        self.reads += 1
        image = self.camera.frame()
        if self._first is None:
            self._first = (image, self.camera.frame_time)
        if self.stale:
            self.stale -= 1
            image, self.frame_time = self._first
            return image
        self.frame_time = self.camera.frame_time
        return image

    def close(self) -> None:
        self.camera.close()


def test_images_are_stamped_with_the_arms_clock_and_a_stale_one_is_read_again(workcell: SimulatedWorkcell) -> None:
    camera = _StaleCamera(workcell.camera)
    env = PegInHoleRealEnv(workcell.driver, camera, workcell.teach(), _GroundTruth(workcell))
    _, info = env.reset(seed=0)
    assert info["frame_age_ms"] == 0.0  # the simulator renders the state it reports
    for _ in range(3):
        _, _, _, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert info["frame_age_ms"] == 0.0
    camera.stale, camera.reads = 2, 0  # the reset's frame, now 133 ms old, twice
    observation, _, _, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert camera.reads == 3 and info["frame_age_ms"] == 0.0
    np.testing.assert_array_equal(observation["image"], workcell.camera.frame())
    camera.stale = 3
    with pytest.raises(CameraFault, match=r"167 ms older than the arm's state after 3 reads \(at most 67 ms"):
        env.step(np.zeros(7, dtype=np.float32))


def test_torque_noise_and_bias_are_seeded(workcell: SimulatedWorkcell) -> None:
    noise = TorqueNoise(std=0.5, bias=(1.0,))
    readings = [SimulatedPanda(workcell.world, noise, seed=seed).read().external_torques for seed in (0, 0, 1)]
    np.testing.assert_array_equal(readings[0], readings[1])
    assert not np.array_equal(readings[0], readings[2])
    assert abs(readings[0].mean() - 1.0) < 1.0  # free motion: the truth is zero
    with pytest.raises(ValueError, match="std"):
        TorqueNoise(std=-1.0)


def test_success_needs_both_classifiers(tmp_path: Path, workcell: SimulatedWorkcell) -> None:
    yes, also_yes, no = (
        constant_classifier(tmp_path / "yes", 5.0, 0),
        constant_classifier(tmp_path / "also_yes", 5.0, 1),
        constant_classifier(tmp_path / "no", -5.0, 2),
    )
    image = workcell.camera.frame()
    assert ClassifierPair(yes, also_yes)(image)
    assert not ClassifierPair(yes, no)(image)
    assert not ClassifierPair(no, yes)(image)
    with pytest.raises(RepresentationError, match="one classifier"):
        ClassifierPair(yes, yes)
    with pytest.raises(RepresentationError, match="image sizes"):
        ClassifierPair(yes, constant_classifier(tmp_path / "small", 5.0, 3, image_size=64))
    env = PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), ClassifierPair(yes, also_yes))
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.zeros(7))
    assert terminated and info["is_success"] and reward == 1.0


class _Seen:
    """A detector that sees success on the frames ``pattern`` says, in turn (the reset's frame first)."""

    image_size = 84

    def __init__(self, pattern: list[bool]) -> None:
        self.pattern, self.calls = pattern, 0

    def __call__(self, image: np.ndarray, reading: object) -> bool:
        self.calls += 1
        return self.pattern[(self.calls - 1) % len(self.pattern)]


class _Scored(_Seen):
    """A scored detector (a :class:`~cfpred.robot.success.ScoredDetector`) that sees success on every frame,
    with the confidences ``confidences`` says, in turn."""

    def __init__(self, confidences: list[float]) -> None:
        super().__init__([True])
        self.confidences = confidences

    def judge(self, image: np.ndarray, reading: object) -> tuple[bool, float]:
        return self(image, reading), self.confidences[(self.calls - 1) % len(self.confidences)]


def test_a_call_logs_the_scored_detectors_least_confidence_over_its_frames(workcell: SimulatedWorkcell) -> None:
    """Three frames in a row at 0.9 (the reset's), 0.7 and 0.95: the call says 0.7; a detector without a
    score logs none."""
    env = PegInHoleRealEnv(
        workcell.driver, workcell.camera, workcell.teach(), _Scored([0.9, 0.7, 0.95]), success_frames=3
    )
    _, info = env.reset(seed=0)
    first, second = env.step(np.zeros(7))[-1], env.step(np.zeros(7))[-1]
    assert "call_confidence" not in info and "call_confidence" not in first
    assert second["is_success"] and second["call_confidence"] == 0.7
    plain = PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _Seen([True]))
    _, info = plain.reset(seed=0)
    assert info["is_success"] and "call_confidence" not in info


def test_review_below_puts_only_the_doubtful_calls_to_the_reviewer(workcell: SimulatedWorkcell) -> None:
    """Calls at 0.7 (reviewed: overruled here) and at 0.9 (not asked: success) under review_below = 0.8; the
    option without a review, or with a detector that gives no confidence, is refused."""
    asked: list[np.ndarray] = []

    def overrule(image: np.ndarray) -> bool:
        asked.append(image)
        return False

    for confidence, ending in ((0.7, "overruled"), (0.9, "success")):
        env = PegInHoleRealEnv(
            workcell.driver, workcell.camera, workcell.teach(), _Scored([confidence]), success_frames=2,
            success_review=overrule, review_below=0.8,
        )  # fmt: skip
        env.reset(seed=0)
        info = env.step(np.zeros(7))[-1]
        assert info["ended_by"] == ending and info["call_confidence"] == confidence
    assert len(asked) == 1
    with pytest.raises(ValueError, match="review_below picks the calls to review by the detector's confidence"):
        PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _Scored([0.7]), review_below=0.8)
    with pytest.raises(ValueError, match="a detector that scores its calls"):
        PegInHoleRealEnv(
            workcell.driver, workcell.camera, workcell.teach(), _Seen([True]), success_review=overrule,
            review_below=0.8,
        )  # fmt: skip


def test_success_frames_ask_the_detector_for_that_many_frames_in_a_row(workcell: SimulatedWorkcell) -> None:
    """Three frames in a row: a detector that always sees success ends the episode at the second step (the
    reset's frame is the first); one that sees it every other frame never does."""
    env = PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _Seen([True]), success_frames=3)
    _, info = env.reset(seed=0)
    ends = [env.step(np.zeros(7))[2] for _ in range(2)]
    assert not info["is_success"] and ends == [False, True]
    env = PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _Seen([True, False]), success_frames=2)
    env.reset(seed=0)
    assert not any(env.step(np.zeros(7))[2] for _ in range(6))
    env.reset(seed=1)  # a new episode counts from nothing
    assert env.success_detector.calls == 8
    with pytest.raises(ValueError, match="success_frames must be >= 1"):
        PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), _Seen([True]), success_frames=0)


def test_a_detector_of_another_image_size_is_refused(tmp_path: Path, workcell: SimulatedWorkcell) -> None:
    first, second = (constant_classifier(tmp_path / name, 1.0, seed, 64) for seed, name in enumerate("ab"))
    pair = ClassifierPair(first, second)
    with pytest.raises(ValueError, match="64-pixel"):
        PegInHoleRealEnv(workcell.driver, workcell.camera, workcell.teach(), pair)


def test_robot_teach_writes_a_target_and_keeps_an_existing_one(tmp_path: Path) -> None:
    out = tmp_path / "target.json"
    result = CliRunner().invoke(cli, ["robot", "teach", "--out", str(out)])
    assert result.exit_code == 0, result.output
    target = TaughtTarget.load(out)
    assert target.robot == "simulated" and 0.0 < target.pose[2, 3] < 0.2
    again = CliRunner().invoke(cli, ["robot", "teach", "--out", str(out)])
    assert again.exit_code == 1 and "--force" in again.output
    franka = CliRunner().invoke(cli, ["robot", "teach", "--out", str(tmp_path / "f.json"), "--robot", "franka"], env={})
    assert franka.exit_code == 2 and "--host" in franka.output


def test_the_docstring_tables_match_the_env(workcell: SimulatedWorkcell) -> None:
    import inspect

    from cfpred.envs.peg_in_hole_real import INFO_KEYS
    from tests.envs.test_peg_in_hole import _documented_table

    documented_info = [row[0] for row in _documented_table(PegInHoleRealEnv.__doc__, "Info")]
    _, info = _env(workcell).reset(seed=0)
    assert tuple(documented_info) == INFO_KEYS and set(info) == set(INFO_KEYS)
    parameters = inspect.signature(PegInHoleRealEnv).parameters
    rows = _documented_table(PegInHoleRealEnv.__doc__, "Arguments")
    assert [row[0] for row in rows] == list(parameters)
    for name, default, _ in rows:
        actual = parameters[name].default
        if default == "":
            assert actual is inspect.Parameter.empty, name
        elif actual is None:
            assert default == "None", name
        elif isinstance(actual, (int, float, tuple)):
            assert eval(default) == actual, name
        else:
            assert default == f"{type(actual).__name__}()", name
