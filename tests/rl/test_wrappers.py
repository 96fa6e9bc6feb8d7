"""The online state [psi, F] and the auxiliary reward."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.controllers import PBVSController
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf import GVFModelError, load
from cfpred.rl.wrappers import (
    AuxiliaryRewardWrapper,
    CounterfactualStateWrapper,
    ScaledActionWrapper,
    make_counterfactual_env,
)


@pytest.mark.parametrize("include_force, size", [(True, 31), (False, 24)])
def test_state_has_the_documented_shape(tiny_gvf_dir, include_force, size) -> None:
    env = make_counterfactual_env(load(tiny_gvf_dir), include_force=include_force)
    observation, info = env.reset(seed=0)
    assert observation.shape == (size,) and observation.dtype == np.float32
    assert env.observation_space.contains(observation)
    assert info["psi"].shape == (24,)
    observation, *_ = env.step(env.action_space.sample())
    assert observation.shape == (size,)
    env.close()


def test_state_is_scaled_psi_then_scaled_torques(tiny_gvf_dir) -> None:
    model = load(tiny_gvf_dir)
    env = CounterfactualStateWrapper(PegInHoleEnv(), model)
    observation, info = env.reset(seed=1)
    np.testing.assert_allclose(observation[:24], info["psi"] / model.output_scale.numpy(), rtol=1e-5)
    np.testing.assert_allclose(observation[24:], env.last_observation["torques"] / np.array([87] * 4 + [12] * 3))


def test_gvf_runs_once_per_step(tiny_gvf_dir, monkeypatch) -> None:
    model = load(tiny_gvf_dir)
    calls = {"count": 0}
    original = model.predict

    def counting(observation):
        calls["count"] += 1
        return original(observation)

    monkeypatch.setattr(model, "predict", counting)
    env = make_counterfactual_env(model)
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    assert calls["count"] == 6  # the reset and five steps


@pytest.mark.parametrize(("alpha_offset", "auxiliary"), [(1.0, True), (0.0, True), (1.0, False)])
def test_rewards_are_alpha_minus_offset_until_success_then_the_success_reward(
    tiny_gvf_dir, alpha_offset, auxiliary
) -> None:
    env = make_counterfactual_env(
        load(tiny_gvf_dir),
        lam=2.0,
        success_reward=10.0,
        alpha_offset=alpha_offset,
        auxiliary_reward=auxiliary,
        action_scale=1.0,
    )
    controller = PBVSController(seed=0)
    _, info = env.reset(seed=0)
    for _ in range(100):
        action, _ = controller.act(env.get_wrapper_attr("last_observation"), info)
        _, reward, terminated, _, info = env.step(action)
        expected_alpha = np.exp(-2.0 * np.linalg.norm(info["psi"]))
        assert info["reward_alpha"] == pytest.approx(expected_alpha)
        assert 0 < info["reward_alpha"] <= 1
        if terminated:
            assert reward == 10.0 and info["reward_success"] == 10.0
            break
        assert reward == pytest.approx(expected_alpha - alpha_offset if auxiliary else 0.0)
        assert info["reward_success"] == 0.0
    assert terminated, "PBVS should succeed on seed 0"


def test_scaled_actions_reach_the_env_and_the_gvf_in_env_units(tiny_gvf_dir) -> None:
    env = make_counterfactual_env(load(tiny_gvf_dir), action_scale=0.3)
    env.reset(seed=0)
    action = np.array([1.0, -1.0, 0.5, 0.0, 0.2, -0.4, 1.0], np.float32)
    env.step(action)
    np.testing.assert_allclose(env.get_wrapper_attr("last_observation")["prev_action"], 0.3 * action, rtol=1e-6)
    with pytest.raises(ValueError, match="action scale"):
        ScaledActionWrapper(PegInHoleEnv(observe_image=False), 0.0)


def test_a_gvf_of_another_image_size_is_refused(tiny_gvf_dir) -> None:
    with pytest.raises(GVFModelError, match="image_size=84"):
        CounterfactualStateWrapper(PegInHoleEnv(image_size=64), load(tiny_gvf_dir))
    with pytest.raises(GVFModelError, match="observe_image"):
        CounterfactualStateWrapper(PegInHoleEnv(observe_image=False), load(tiny_gvf_dir))


def test_reward_wrapper_needs_the_state_wrapper() -> None:
    env = AuxiliaryRewardWrapper(PegInHoleEnv(observe_image=False))
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="CounterfactualStateWrapper"):
        env.step(np.zeros(7, np.float32))
    with pytest.raises(ValueError, match="lam"):
        AuxiliaryRewardWrapper(PegInHoleEnv(observe_image=False), lam=0.0)
