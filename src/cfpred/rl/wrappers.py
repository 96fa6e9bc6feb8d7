"""Gymnasium wrappers: the paper's online state x_t = [psi_t, F_t] and its auxiliary reward.

``CounterfactualStateWrapper`` runs the frozen GVF once per step on (I_t, J_t, a_{t-1}) and replaces the
observation by [psi_t, F_t] (or psi_t alone, the paper's ablation without force). It puts the raw psi_t into
``info["psi"]`` so that reward wrappers use it without a second forward pass.

``ScaledActionWrapper`` shrinks the policy's unit action to a fraction of the env's, so that SAC explores
at a safe speed while the GVF keeps seeing actions in the units it was trained on.

``AuxiliaryRewardWrapper`` gives r_t = success_reward on success, else alpha_t - alpha_offset with
alpha_t = exp(-lambda * ||psi_t||) (or 0: the terminal reward alone, the baseline it is measured against).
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
            raise GVFModelError(
                f"the GVF model was trained on {model.image_size} x {model.image_size} images, the env "
                f"gives {space['image'].shape[:2]}; make the env with image_size={model.image_size}"
            )
    network = model.network_config
    if space["joints"].shape != (network.joint_dim,) or env.action_space.shape != (network.action_dim,):
        raise GVFModelError(
            f"the GVF model expects {network.joint_dim} joints and {network.action_dim}-D actions, "
            f"the env has {space['joints'].shape} and {env.action_space.shape}"
        )


class InfoStateWrapper(gym.Wrapper):
    """Base of the state wrappers: ``state(observation, info)`` maps the env's Dict to a vector, and may
    put what reward wrappers need (``info["psi"]``) into ``info``, on reset and on every step."""

    def state(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        """The policy's state for the env's observation and info."""
        raise NotImplementedError

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets the env and returns the state."""
        observation, info = self.env.reset(**kwargs)
        return self.state(observation, info), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps the env and returns the state."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self.state(observation, info), reward, terminated, truncated, info


class CounterfactualStateWrapper(InfoStateWrapper):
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
        self.psi_scale = (
            model.output_scale.numpy().astype(np.float32)
            if normalise
            else np.ones(model.questions.num_outputs, np.float32)
        )
        self.torque_scale = JOINT_TORQUE_LIMITS.astype(np.float32) if normalise else np.ones(7, np.float32)
        size = model.questions.num_outputs + (len(self.torque_scale) if include_force else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.last_observation: dict[str, np.ndarray] | None = None

    def state(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        """[psi / scale, F / limits] from one GVF forward pass; the raw psi goes into ``info["psi"]``."""
        self.last_observation = observation  # the raw Dict (image included), e.g. for videos
        psi = self.model.predict(observation).astype(np.float32)
        info["psi"] = psi
        return self.policy_state(psi, observation["torques"])

    def policy_state(self, psi: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """The policy's state for psi and the joint torques, one (``(24,)``, ``(7,)``) or a batch (``(N, .)``)."""
        parts = [psi / self.psi_scale]
        if self.include_force:
            parts.append(torques / self.torque_scale)
        return np.concatenate(parts, axis=-1).astype(np.float32)


class AuxiliaryRewardWrapper(gym.Wrapper):
    """r_t = success_reward if the step succeeds, else alpha_t - alpha_offset, alpha_t = exp(-lambda ||psi_t||).

    Must wrap a :class:`CounterfactualStateWrapper` or another :class:`InfoStateWrapper` that sets
    ``info["psi"]``. The terms go into ``info`` as ``reward_alpha`` (alpha_t itself) and ``reward_success``.

    Why the offset: success terminates the episode, while a time limit only truncates it (SAC bootstraps
    through it). With the paper's literal r_t = alpha_t in (0, 1], staying near psi = 0 without inserting
    is worth about alpha / (1 - gamma) = 100 at gamma = 0.99, more than any success reward of order +10,
    so SAC learns to hover at the hole (measured: 0 successes in 600 episodes even on the true pose; the
    README's *Online learning* section). With ``alpha_offset=1`` every step that does not succeed costs
    1 - alpha_t >= 0: alpha still ranks states exactly as the paper's does and still pulls exploration
    toward the target, but ending the episode by inserting now beats waiting.

    Args:
        env: A counterfactual-state-wrapped env.
        lam: lambda, the scale of ||psi|| in the exponent (``benchmarks/reward_scale.py`` sweeps it).
        success_reward: Reward on success (the paper's terminal setting uses +10).
        alpha_offset: Subtracted from alpha_t on every step that does not succeed; 0 is the paper's literal
            reward.
        auxiliary: False gives the terminal reward alone (success_reward on success, else 0), the baseline
            the auxiliary reward is measured against; ``info`` still holds alpha_t.
    """

    def __init__(
        self,
        env: gym.Env,
        lam: float = 0.3,
        success_reward: float = 10.0,
        alpha_offset: float = 1.0,
        auxiliary: bool = True,
    ) -> None:
        super().__init__(env)
        if not lam > 0:
            raise ValueError(f"lam must be positive, got {lam}")
        if not np.isfinite(success_reward) or not np.isfinite(alpha_offset):
            raise ValueError(f"success_reward and alpha_offset must be finite, got {success_reward}, {alpha_offset}")
        self.lam = lam
        self.success_reward = success_reward
        self.alpha_offset = alpha_offset
        self.auxiliary = auxiliary

    def alpha_of(self, psi: np.ndarray) -> np.ndarray:
        """alpha_t = exp(-lambda ||psi_t||) for one psi (``(24,)``) or a batch (``(N, 24)``)."""
        return np.exp(-self.lam * np.linalg.norm(psi, axis=-1))

    def reward_of(self, alpha: np.ndarray, success: np.ndarray) -> np.ndarray:
        """r_t for alpha_t and the success flags, one or a batch."""
        otherwise = alpha - self.alpha_offset if self.auxiliary else np.zeros_like(alpha)
        return np.where(success, self.success_reward, otherwise)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps and replaces the reward; the raw terms go into ``info``."""
        observation, _, terminated, truncated, info = self.env.step(action)
        if "psi" not in info:
            raise RuntimeError("AuxiliaryRewardWrapper needs info['psi']: wrap a CounterfactualStateWrapper")
        alpha = float(self.alpha_of(info["psi"]))
        success = bool(info["is_success"])
        info["reward_alpha"] = alpha
        info["reward_success"] = self.success_reward if success else 0.0
        return observation, float(self.reward_of(np.float64(alpha), np.bool_(success))), terminated, truncated, info


class ScaledActionWrapper(gym.ActionWrapper):
    """The env receives ``scale * action``: the policy's Box(-1, 1) covers a fraction of the env's action box.

    Why not a smaller ``max_joint_velocity``: the GVF takes a_{t-1} as input and its demon continues it, both
    in the units of the offline data (the env's default scale); the env's ``prev_action`` stays in those
    units under this wrapper.

    Args:
        env: Any env with a symmetric Box action space.
        scale: Fraction in (0, 1].
    """

    def __init__(self, env: gym.Env, scale: float) -> None:
        super().__init__(env)
        if not 0 < scale <= 1:
            raise ValueError(f"action scale must be in (0, 1], got {scale}")
        self.scale = scale

    def action(self, action: np.ndarray) -> np.ndarray:
        """Scales the policy's action into the env's units."""
        return self.scale * np.asarray(action)


def make_counterfactual_env(
    model: GVFModel,
    include_force: bool = True,
    lam: float = 0.3,
    success_reward: float = 10.0,
    alpha_offset: float = 1.0,
    auxiliary_reward: bool = True,
    action_scale: float = 0.3,
    seed: int | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """The online env of the paper: peg-in-hole -> [psi, F] state -> auxiliary reward, with the time limit.

    ``action_scale`` (:class:`ScaledActionWrapper`) is the policy's speed as a fraction of the env's unit
    action (1 rad/s); the other arguments are those of the wrappers, ``env_kwargs`` go to ``PegInHoleEnv``.
    """
    from cfpred.envs import MAX_EPISODE_STEPS

    env = gym.wrappers.TimeLimit(PegInHoleEnv(image_size=model.image_size or 84, **env_kwargs), MAX_EPISODE_STEPS)
    env = AuxiliaryRewardWrapper(
        CounterfactualStateWrapper(env, model, include_force),
        lam=lam,
        success_reward=success_reward,
        alpha_offset=alpha_offset,
        auxiliary=auxiliary_reward,
    )
    env = ScaledActionWrapper(env, action_scale)
    if seed is not None:
        env.action_space.seed(seed)
    return env
