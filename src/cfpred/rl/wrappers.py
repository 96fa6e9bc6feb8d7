"""Gymnasium wrappers: the paper's online state x_t = [psi_t, F_t] and its auxiliary reward.

``CounterfactualStateWrapper`` runs the frozen GVF once per step on (I_t, J_t, a_{t-1}) and replaces the
observation by [psi_t, F_t] (or psi_t alone, the paper's ablation without force). It puts the raw psi_t into
``info["psi"]`` so that reward wrappers use it without a second forward pass.

``AuxiliaryRewardWrapper`` gives r_t = success_reward on success, else alpha_t = exp(-lambda * ||psi_t||).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf.model import GVFModel, GVFModelError
from cfpred.sim.robot import JOINT_TORQUE_LIMITS


def check_gvf_matches_env(model: GVFModel, env: gym.Env) -> None:
    """Refuses a GVF model trained for another observation layout than ``env``'s.

    Raises:
        GVFModelError: the image size, joint or action dimension differ, or the env has no image.
    """
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or "joints" not in space.spaces:
        raise GVFModelError(f"the env's observations must be a Dict with joints, got {space}")
    if model.image_size is not None:
        if "image" not in space.spaces:
            raise GVFModelError("the GVF model needs images but the env has observe_image=False")
        if space["image"].shape != (model.image_size, model.image_size, 3):
            raise GVFModelError(f"the GVF model was trained on {model.image_size} x {model.image_size} images, the env "
                                f"gives {space['image'].shape[:2]}; make the env with image_size={model.image_size}")
    network = model.network_config
    if space["joints"].shape != (network.joint_dim,) or env.action_space.shape != (network.action_dim,):
        raise GVFModelError(f"the GVF model expects {network.joint_dim} joints and {network.action_dim}-D actions, "
                            f"the env has {space['joints'].shape} and {env.action_space.shape}")


class CounterfactualStateWrapper(gym.Wrapper):
    """Observation x_t = [psi_t / scale, F_t / torque limits] (31-D for the default GVF), float32.

    Args:
        env: The peg-in-hole env (Dict observations with image, joints, torques, prev_action).
        model: The frozen GVF model.
        include_force: Append the joint torques F_t (False: the paper's ablation without force).
        normalise: Divide psi by the model's output scale and torques by Franka's torque limits, so that
            the policy sees inputs of order one. ``info["psi"]`` is always the raw psi.
    """

    def __init__(self, env: gym.Env, model: GVFModel, include_force: bool = True, normalise: bool = True) -> None:
        super().__init__(env)
        check_gvf_matches_env(model, env)
        self.model = model.eval()
        self.include_force = include_force
        self.psi_scale = model.output_scale.numpy().astype(np.float32) if normalise else np.ones(
            model.questions.num_outputs, np.float32)
        self.torque_scale = JOINT_TORQUE_LIMITS.astype(np.float32) if normalise else np.ones(7, np.float32)
        size = model.questions.num_outputs + (len(self.torque_scale) if include_force else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.last_observation: dict[str, np.ndarray] | None = None

    def _state(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        self.last_observation = observation  # the raw Dict (image included), e.g. for videos
        psi = self.model.predict(observation).astype(np.float32)
        info["psi"] = psi
        parts = [psi / self.psi_scale]
        if self.include_force:
            parts.append(observation["torques"] / self.torque_scale)
        return np.concatenate(parts).astype(np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets the env and returns [psi, F] with ``info["psi"]``."""
        observation, info = self.env.reset(**kwargs)
        return self._state(observation, info), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps the env and returns [psi, F] with ``info["psi"]``."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self._state(observation, info), reward, terminated, truncated, info


class AuxiliaryRewardWrapper(gym.Wrapper):
    """r_t = success_reward if the step succeeds, else alpha_t = exp(-lambda * ||psi_t||), alpha in (0, 1].

    Must wrap a :class:`CounterfactualStateWrapper` (it reads ``info["psi"]``). The terms go into ``info``
    as ``reward_alpha`` and ``reward_success``.

    Args:
        env: A counterfactual-state-wrapped env.
        lam: lambda, the scale of ||psi|| in the exponent. The default 1 gives the largest contrast of alpha
            between states near the target (< 2 cm: mean 0.86) and far from it (> 10 cm: 0.02) on the
            default dataset (``benchmarks/reward_scale.py``; 0.3 keeps alpha more graded far away: 0.19).
        success_reward: Reward on success (the paper's terminal setting uses +10).
    """

    def __init__(self, env: gym.Env, lam: float = 1.0, success_reward: float = 10.0) -> None:
        super().__init__(env)
        if not lam > 0:
            raise ValueError(f"lam must be positive, got {lam}")
        self.lam = lam
        self.success_reward = success_reward

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps and replaces the reward; the raw terms go into ``info``."""
        observation, _, terminated, truncated, info = self.env.step(action)
        if "psi" not in info:
            raise RuntimeError("AuxiliaryRewardWrapper needs info['psi']: wrap a CounterfactualStateWrapper")
        alpha = float(np.exp(-self.lam * np.linalg.norm(info["psi"])))
        success = bool(info["is_success"])
        info["reward_alpha"] = alpha
        info["reward_success"] = self.success_reward if success else 0.0
        return observation, (self.success_reward if success else alpha), terminated, truncated, info


def make_counterfactual_env(model: GVFModel, include_force: bool = True, lam: float = 1.0,
                            success_reward: float = 10.0, seed: int | None = None,
                            **env_kwargs: Any) -> gym.Env:
    """The online env of the paper: peg-in-hole -> [psi, F] state -> auxiliary reward, with the time limit."""
    from cfpred.envs import MAX_EPISODE_STEPS

    env = gym.wrappers.TimeLimit(PegInHoleEnv(image_size=model.image_size or 84, **env_kwargs), MAX_EPISODE_STEPS)
    env = AuxiliaryRewardWrapper(CounterfactualStateWrapper(env, model, include_force), lam, success_reward)
    if seed is not None:
        env.action_space.seed(seed)
    return env
