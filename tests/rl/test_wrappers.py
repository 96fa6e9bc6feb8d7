"""The online env: the state [features, F], the rewards, the action scale, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.controllers import PBVSController
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf import GVFModelError, load
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.rewards import AuxiliaryReward
from cfpred.rl.wrappers import PsiWrapper, RewardWrapper, ScaledActionWrapper, make_online_env


def _env(gvf_dir, **overrides):
    return make_online_env(PolicyTrainConfig(gvf=str(gvf_dir), **overrides), load(gvf_dir))


@pytest.mark.parametrize("include_force, size", [(True, 31), (False, 24)])
def test_state_has_the_documented_shape(tiny_gvf_dir, include_force, size) -> None:
    env = _env(tiny_gvf_dir, include_force=include_force)
    observation, info = env.reset(seed=0)
    env.action_space.seed(0)
    assert observation.shape == (size,) and observation.dtype == np.float32
    assert env.observation_space.contains(observation)
    assert info["psi"].shape == (24,)
    observation, *_ = env.step(env.action_space.sample())
    assert observation.shape == (size,)
    env.close()


def test_state_is_scaled_psi_then_scaled_torques(tiny_gvf_dir) -> None:
    model = load(tiny_gvf_dir)
    env = make_online_env(PolicyTrainConfig(gvf=str(tiny_gvf_dir)), model)
    observation, info = env.reset(seed=1)
    raw = env.get_wrapper_attr("last_observation")
    np.testing.assert_allclose(observation[:24], info["psi"] / model.output_scale.numpy(), rtol=1e-5)
    np.testing.assert_allclose(observation[24:], raw["torques"] / np.array([87] * 4 + [12] * 3), rtol=1e-6)


def test_gvf_runs_once_per_step(tiny_gvf_dir, monkeypatch) -> None:
    model = load(tiny_gvf_dir)
    calls = {"count": 0}
    original = model.predict

    def counting(observation):
        calls["count"] += 1
        return original(observation)

    monkeypatch.setattr(model, "predict", counting)
    env = make_online_env(PolicyTrainConfig(gvf=str(tiny_gvf_dir)), model)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5):
        env.step(env.action_space.sample())
    assert calls["count"] == 6  # the reset and five steps: the state and the reward share one pass


@pytest.mark.parametrize("alpha_offset", [1.0, 0.0])
def test_auxiliary_rewards_are_alpha_minus_offset_until_success_then_the_success_reward(
    tiny_gvf_dir, alpha_offset
) -> None:
    env = _env(tiny_gvf_dir, lam=2.0, success_reward=10.0, alpha_offset=alpha_offset, action_scale=1.0)
    controller = PBVSController(seed=0)
    _, info = env.reset(seed=0)
    for _ in range(100):
        action, _ = controller.act(env.get_wrapper_attr("last_observation"), info)
        _, reward, terminated, _, info = env.step(action)
        expected_alpha = np.exp(-2.0 * np.linalg.norm(info["psi"]))
        assert info["reward_alpha"] == pytest.approx(expected_alpha)
        assert 0 < info["reward_alpha"] <= 1
        if terminated:
            assert reward == 10.0
            break
        assert reward == pytest.approx(expected_alpha - alpha_offset)
    assert terminated, "PBVS should succeed on seed 0"


def test_scaled_actions_reach_the_env_and_the_gvf_in_env_units(tiny_gvf_dir) -> None:
    env = _env(tiny_gvf_dir, action_scale=0.3)
    env.reset(seed=0)
    action = np.array([1.0, -1.0, 0.5, 0.0, 0.2, -0.4, 1.0], np.float32)
    env.step(action)
    np.testing.assert_allclose(env.get_wrapper_attr("last_observation")["prev_action"], 0.3 * action, rtol=1e-6)
    with pytest.raises(ValueError, match="action scale"):
        ScaledActionWrapper(PegInHoleEnv(observe_image=False), 0.0)


def test_a_gvf_of_another_image_size_is_refused(tiny_gvf_dir) -> None:
    with pytest.raises(GVFModelError, match="image_size=84"):
        PsiWrapper(PegInHoleEnv(image_size=64), load(tiny_gvf_dir))
    with pytest.raises(GVFModelError, match="observe_image"):
        PsiWrapper(PegInHoleEnv(observe_image=False), load(tiny_gvf_dir))
    with pytest.raises(GVFModelError, match="image_size=84"):
        _env(tiny_gvf_dir, env_kwargs={"image_size": 64})


def test_a_reward_that_reads_psi_needs_the_psi_wrapper() -> None:
    env = RewardWrapper(PegInHoleEnv(observe_image=False), AuxiliaryReward(0.3, 10.0, 1.0))
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="PsiWrapper"):
        env.step(np.zeros(7, np.float32))
    with pytest.raises(ValueError, match="lam"):
        AuxiliaryReward(0.0, 10.0, 1.0)


def test_the_true_pose_with_the_oracle_reward_needs_no_gvf_and_renders_no_image() -> None:
    env = make_online_env(PolicyTrainConfig(state="true_pose", reward="oracle"), None)
    observation, info = env.reset(seed=0)
    assert observation.shape == (13,) and "psi" not in info
    assert "image" not in env.get_wrapper_attr("last_observation")
    _, reward, *_, info = env.step(np.zeros(7, np.float32))
    assert -1.0 <= reward <= 0.0 and 0 < info["reward_stage"] <= 6


def test_the_online_env_takes_the_gvf_datas_env_settings_and_refuses_others(tiny_gvf_dir) -> None:
    model = load(tiny_gvf_dir)
    assert model.data_env_kwargs == {"image_size": 84, "randomize_slot": True}
    model.data_env_kwargs = {**model.data_env_kwargs, "randomize_slot": False}  # as if trained on a fixed slot
    env = make_online_env(PolicyTrainConfig(gvf=str(tiny_gvf_dir)), model)
    assert env.unwrapped.randomize_slot is False
    with pytest.raises(GVFModelError, match="randomize_slot=False and this run asks for randomize_slot=True"):
        make_online_env(PolicyTrainConfig(gvf=str(tiny_gvf_dir), env_kwargs={"randomize_slot": True}), model)
