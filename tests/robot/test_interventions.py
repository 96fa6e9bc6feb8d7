"""The operator's interventions (``--intervention``): a twist from the input device replaces the policy's
action, the arm moves as the twist asks, the replay buffer stores the operator's action and the episode log
counts the steps; evaluations do not read the device. A SpaceMouse is hardware: a scripted twist source
stands in for it (the device's own adapter is a thin reading of pyspacemouse's six axes)."""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import numpy as np
import pytest

from cfpred.gvf import load as load_gvf
from cfpred.rl import learners as learners_module
from cfpred.rl import wrappers as wrappers_module
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.run_dir import CHECKPOINT_DIR, read_episodes
from cfpred.rl.train import train_policy
from cfpred.rl.wrappers import make_online_env
from cfpred.robot import interventions
from cfpred.robot.interventions import OPERATOR_LINEAR_SPEED, twist_to_joint_velocities
from cfpred.sim.kinematics import PandaKinematics
from tests.configs import small_run
from tests.robot.classifiers import taught_target_and_pair

UP = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


@dataclasses.dataclass
class ScriptedTwists:
    """Every ``every``-th read is a full upward twist, the others the device at rest; counts its reads."""

    every: int = 3
    reads: int = 0
    closed: bool = False

    def read(self) -> np.ndarray | None:
        self.reads += 1
        return UP.copy() if self.reads % self.every == 0 else None

    def close(self) -> None:
        self.closed = True


@pytest.fixture(scope="module")
def robot_inputs(tmp_path_factory) -> tuple[Path, Path]:
    return taught_target_and_pair(tmp_path_factory.mktemp("robot"), bias=-5.0)


@pytest.fixture
def source(monkeypatch) -> ScriptedTwists:
    scripted = ScriptedTwists()
    monkeypatch.setattr(interventions, "open_intervention", lambda name: scripted)
    return scripted


def _config(gvf: Path, target: Path, classifiers: Path, **overrides) -> PolicyTrainConfig:
    values = {"gvf": str(gvf), "robot": "simulated", "target": str(target), "success_classifiers": str(classifiers)}
    return small_run(**{**values, "intervention": "spacemouse", "steps": 150, "eval_interval": 75, **overrides})


def test_a_twist_becomes_the_joint_velocities_that_make_it() -> None:
    joints = np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8])
    _, jacobian = PandaKinematics().ee_transform_and_jacobian(joints)
    twist = jacobian @ twist_to_joint_velocities(UP, jacobian)
    np.testing.assert_allclose(twist, [0, 0, OPERATOR_LINEAR_SPEED, 0, 0, 0], atol=5e-4)  # the damping's shortfall
    for bad in (np.ones(5), np.full(6, 1.5), np.full(6, np.nan)):
        with pytest.raises(ValueError, match="6 finite numbers in"):
            twist_to_joint_velocities(bad, jacobian)


def test_the_operators_twist_replaces_the_policys_action(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, source: ScriptedTwists
) -> None:
    env = make_online_env(_config(tiny_gvf_dir, *robot_inputs), load_gvf(tiny_gvf_dir))
    env.reset(seed=0)
    heights = [env.unwrapped._reading.ee_pose[2, 3]]
    operator_actions, prev_actions = [], []
    for _ in range(6):
        _, _, _, _, info = env.step(np.zeros(7, np.float32))  # the policy asks for rest
        heights.append(env.unwrapped._reading.ee_pose[2, 3])
        operator_actions.append(info.get("operator_action"))
        prev_actions.append(env.get_wrapper_attr("last_observation")["prev_action"])
    assert [action is not None for action in operator_actions] == [False, False, True, False, False, True]
    action = operator_actions[2]
    assert action.dtype == np.float32 and np.abs(action).max() <= 1 and np.abs(action).max() > 0
    # the env's previous action is the operator's, in the env's units (the policy's times the action scale)
    np.testing.assert_allclose(prev_actions[2], env.get_wrapper_attr("scale") * action, rtol=1e-6)
    np.testing.assert_array_equal(prev_actions[3], 0)
    assert heights[3] > heights[2] + 0.3 * OPERATOR_LINEAR_SPEED / 30  # it moved up, as the twist asked
    env.set_wrapper_attr("accepting", False)
    assert all("operator_action" not in env.step(np.zeros(7, np.float32))[4] for _ in range(3))
    assert source.reads == 6
    env.close()
    assert source.closed


def test_the_replay_buffer_stores_the_operators_actions_and_the_log_counts_them(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path, source: ScriptedTwists, monkeypatch
) -> None:
    stepped, added = [], []
    step, add = wrappers_module.InterventionWrapper.step, learners_module.LocalLearner.add

    def recording_step(self, action):
        result = step(self, action)
        if self.accepting:
            stepped.append((np.asarray(action).copy(), result[4].get("operator_action")))
        return result

    def recording_add(self, transition):
        added.append((np.asarray(transition.action).copy(), transition.operator))
        return add(self, transition)

    monkeypatch.setattr(wrappers_module.InterventionWrapper, "step", recording_step)
    monkeypatch.setattr(learners_module.LocalLearner, "add", recording_add)
    train_policy(_config(tiny_gvf_dir, *robot_inputs), tmp_path / "run", progress=False)
    assert len(added) == len(stepped) == 150  # evaluations neither read the device nor fill the buffer
    operator_steps = [i for i, (_, operator) in enumerate(stepped) if operator is not None]
    assert len(operator_steps) == 50
    for (stored, marked), (policy, operator) in zip(added, stepped, strict=True):
        np.testing.assert_array_equal(stored, policy if operator is None else operator)
        assert marked == (operator is not None)
    # The checkpoint's buffer keeps the marks its minibatches sample by (a resumed run samples the same).
    with open(tmp_path / "run" / CHECKPOINT_DIR / "replay_buffer.pkl", "rb") as file:
        marks = pickle.load(file)["arrays"]["operator"][:150, 0]
    assert marks.tolist() == [operator is not None for _, operator in stepped]
    episodes = read_episodes(tmp_path / "run")
    assert sum(row.interventions for row in episodes) == sum(1 for i in operator_steps if i < episodes[-1].step)


def test_interventions_are_a_robot_runs_and_a_known_device(robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path) -> None:
    with pytest.raises(ValueError, match="on a robot run"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), intervention="spacemouse")
    with pytest.raises(ValueError, match="one of spacemouse"):
        _config(tiny_gvf_dir, *robot_inputs, intervention="joystick")
    with pytest.raises(ValueError, match="goes with --intervention"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), operator_fraction=0.25)
    with pytest.raises(ValueError, match=r"in \[0, 1\)"):
        _config(tiny_gvf_dir, *robot_inputs, operator_fraction=1.0)
    with pytest.raises(ValueError, match="n_steps must be 1 with --intervention"):
        _config(tiny_gvf_dir, *robot_inputs, n_steps=3)
    assert _config(tiny_gvf_dir, *robot_inputs, n_steps=3, operator_fraction=0.0).n_steps == 3
