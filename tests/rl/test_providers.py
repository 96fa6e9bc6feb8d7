"""The state and reward registries: names, refusals, and each reward's values on hand-made infos."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.rewards import REWARDS, OracleReward, TerminalReward, build_reward, stops_as_failures
from cfpred.rl.states import STATES, TruePoseState, build_state


def test_unknown_names_and_a_missing_gvf_are_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="unknown state 'pixels'; choose one of psi, true_pose, classifier_features"):
        PolicyTrainConfig(gvf="g", state="pixels")
    with pytest.raises(ValueError, match="unknown reward 'vice2'; choose one of auxiliary, terminal, oracle"):
        PolicyTrainConfig(gvf="g", reward="vice2")
    with pytest.raises(ValueError, match="reads psi: give the GVF"):
        PolicyTrainConfig(state="true_pose", reward="auxiliary")
    with pytest.raises(ValueError, match="needs a GVF"):
        build_state(PolicyTrainConfig(gvf="g"), None)
    with pytest.raises(ValueError, match="reads a trained model: give its directory"):
        PolicyTrainConfig(gvf="g", state="pose_features")
    assert not PolicyTrainConfig(state="true_pose", reward="terminal").needs_gvf
    assert set(STATES) == {"psi", "true_pose", "classifier_features", "pose_features", "end_to_end"}
    assert set(REWARDS) == {"auxiliary", "terminal", "oracle", "vice"}


def test_the_terminal_reward_is_the_papers_plus_and_minus_ten() -> None:
    reward = build_reward(PolicyTrainConfig(state="true_pose", reward="terminal"))
    assert isinstance(reward, TerminalReward)
    success = np.array([True, False, False, True])
    truncated = np.array([False, True, False, True])
    np.testing.assert_array_equal(reward.rewards({"is_success": success}, truncated), [10, -10, 0, 10])
    assert reward.rewards({"is_success": np.bool_(False)}, np.bool_(True)) == -10


def test_a_stop_made_a_failure_is_terminal_with_the_penalty_and_a_success_stays_one() -> None:
    # Steps: plain; a stop; a stop on the step the detector also called success; a time limit without a stop.
    rewards = np.array([-0.2, -0.3, 10.0, -0.4])
    terminated = np.array([False, False, True, False])
    truncated = np.array([False, True, True, True])
    stopped = np.array([False, True, True, False])
    new_rewards, new_terminated, new_truncated = stops_as_failures(rewards, terminated, truncated, stopped, 10.0)
    np.testing.assert_array_equal(new_rewards, [-0.2, -10.0, 10.0, -0.4])
    np.testing.assert_array_equal(new_terminated, [False, True, True, False])
    np.testing.assert_array_equal(new_truncated, [False, False, True, True])
    np.testing.assert_array_equal(rewards, [-0.2, -0.3, 10.0, -0.4])  # the inputs are left as they were


def test_a_stop_penalty_is_refused_off_the_robot_with_vice_and_below_zero(tiny_gvf_dir) -> None:
    with pytest.raises(ValueError, match="the robot's safety stops \\(--robot\\); the simulator has none"):
        PolicyTrainConfig(state="true_pose", reward="oracle", stop_penalty=10.0)
    robot = {"gvf": str(tiny_gvf_dir), "robot": "simulated", "target": "t.json", "success_classifiers": "pair"}
    with pytest.raises(ValueError, match="reward 'vice' takes the terminal transitions for successes"):
        PolicyTrainConfig(**robot, reward="vice", prior_data="d", stop_penalty=10.0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="stop_penalty must be a non-negative number or None"):
            PolicyTrainConfig(**robot, stop_penalty=bad)
    assert PolicyTrainConfig(**robot, stop_penalty=0.0).stop_penalty == 0.0


def _oracle_info(lateral: float, depth: float, tilt: float = 0.0, success: bool = False) -> dict[str, np.ndarray]:
    return {
        "lateral_error": np.float64(lateral),
        "insertion_depth": np.float64(depth),
        "tilt_error": np.float64(tilt),
        "is_success": np.bool_(success),
    }


def test_the_oracle_reward_rises_through_its_stages_and_costs_until_success() -> None:
    reward = OracleReward(success_reward=10.0)
    path = [  # far away, closer, aligned above the hole, aligned and upright, entering, deep, success
        _oracle_info(0.15, -0.10),
        _oracle_info(0.03, -0.02),
        _oracle_info(0.004, -0.01, tilt=0.1),
        _oracle_info(0.0005, -0.001, tilt=0.0),
        _oracle_info(0.0005, 0.005),
        _oracle_info(0.0005, 0.019),
    ]
    values = [float(reward.rewards(info, np.bool_(False))) for info in path]
    assert values == sorted(values) and len(set(values)) == len(values)
    assert all(-1.0 <= value <= 0.0 for value in values)
    assert reward.rewards(_oracle_info(0.0005, 0.02, success=True), np.bool_(False)) == 10.0
    stages = [float(reward.terms(info)["reward_stage"]) for info in path]
    assert stages[0] < 1 < stages[2] <= 2 and 4 < stages[4] < stages[5] <= 6
    batch = {key: np.array([info[key] for info in path]) for key in path[0]}
    np.testing.assert_allclose(reward.rewards(batch, np.zeros(len(path), bool)), values)


def test_the_true_pose_state_scales_the_pose_to_order_one() -> None:
    state = TruePoseState()
    pose = np.array([0.1, -0.05, 0.2, 0.3, 0.0, -0.15])
    np.testing.assert_allclose(state.features({}, {"relative_pose": pose}), [1, -0.5, 2, 1, 0, -0.5], rtol=1e-6)
    assert state.features({}, {"relative_pose": np.stack([pose, pose])}).shape == (2, 6)


def test_the_psi_state_keeps_the_chosen_horizons_in_the_gvfs_order_and_refuses_others() -> None:
    from cfpred.gvf.model import GVFModel
    from cfpred.gvf.network import NetworkConfig
    from cfpred.gvf.questions import GVFQuestions

    questions = GVFQuestions()  # gammas 0, 0.5, 0.9, 0.95; 6 cumulant components each, gamma-major
    model = GVFModel(questions, NetworkConfig(image_size=None, joint_dim=7, action_dim=7, num_outputs=24))
    model.output_scale.copy_(model.output_scale.new_tensor(np.arange(1, 25)))
    psi = np.arange(1, 25, dtype=np.float32) * 2  # every prediction is twice its output scale

    full = build_state(PolicyTrainConfig(gvf="g"), model)
    assert full.size == 24 and np.allclose(full.features({}, {"psi": psi}), 2)
    kept = build_state(PolicyTrainConfig(gvf="g", psi_gammas=(0.95, 0.0)), model)
    assert kept.size == 12
    batch = np.stack([psi, psi + 24])
    features = kept.features({}, {"psi": batch})
    assert features.shape == (2, 12)
    assert np.allclose(features[0], 2)
    assert np.allclose(features[1], (np.r_[1:7, 19:25] * 2 + 24) / np.r_[1:7, 19:25])  # gamma 0's, then 0.95's

    with pytest.raises(ValueError, match=r"psi_gammas \[0.99\] are not discounts of the GVF; its discounts: "):
        build_state(PolicyTrainConfig(gvf="g", psi_gammas=(0.5, 0.99)), model)
    with pytest.raises(ValueError, match="distinct discounts in"):
        PolicyTrainConfig(gvf="g", psi_gammas=(0.5, 0.5))
    with pytest.raises(ValueError, match="distinct discounts in"):
        PolicyTrainConfig(gvf="g", psi_gammas=())
    with pytest.raises(ValueError, match="not of state 'true_pose'"):
        PolicyTrainConfig(state="true_pose", reward="terminal", psi_gammas=(0.0,))
