"""Gymnasium wrappers that make the peg-in-hole env the policy's env: its state, its reward, its speed.

The online env is ``TimeLimit(PegInHoleEnv)``, then:

1. :class:`PsiWrapper` (when the state or the reward needs psi): runs the frozen GVF once per step on
   (I_t, J_t, a_{t-1}) and puts psi_t into ``info["psi"]``, the observation passing through;
2. :class:`StateWrapper`: the policy's observation [features, F_t] from a :mod:`cfpred.rl.states` provider;
3. :class:`RewardWrapper`: the reward of a :mod:`cfpred.rl.rewards` provider;
4. :class:`StopPenaltyWrapper` (a robot run with ``--stop-penalty``): a safety stop or reflex as a failure;
5. :class:`ScaledActionWrapper`: the policy's unit action as a fraction of the env's;
6. :class:`InterventionWrapper` (a robot run with ``--intervention``): the operator's correction in place of
   the policy's action while the operator moves the input device.

:func:`make_online_env` builds that chain for a :class:`~cfpred.rl.config.PolicyTrainConfig`; its default
(state ``psi``, reward ``auxiliary``) is the paper's [psi_t, F_t] with the auxiliary reward.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cfpred.data.dataset import ROBOT_STOP_KEYS
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf.model import GVFModel, GVFModelError
from cfpred.rl.rewards import RewardProvider, build_reward, stops_as_failures
from cfpred.rl.states import StateProvider, build_state
from cfpred.robot import interventions
from cfpred.robot.interventions import twist_to_joint_velocities
from cfpred.sim.robot import JOINT_TORQUE_LIMITS
from cfpred.task import IMAGE_SIZE

if TYPE_CHECKING:
    from cfpred.rl.config import PolicyTrainConfig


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
                f"gives {space['image'].shape}; make the env with image_size={model.image_size}"
            )
    network = model.network_config
    if space["joints"].shape != (network.joint_dim,) or env.action_space.shape != (network.action_dim,):
        raise GVFModelError(
            f"the GVF model expects {network.joint_dim} joints and {network.action_dim}-D actions, "
            f"the env has {space['joints'].shape} and {env.action_space.shape}"
        )


class PsiWrapper(gym.Wrapper):
    """Puts psi_t = GVF(I_t, J_t, a_{t-1}) into ``info["psi"]`` on reset and on every step: one forward pass
    that the state and the reward both read. The observation passes through unchanged.

    Args:
        env: The peg-in-hole env (Dict observations with image, joints and prev_action).
        model: The frozen GVF model.

    Raises:
        GVFModelError: the model was trained for another observation layout than the env's.
    """

    def __init__(self, env: gym.Env, model: GVFModel) -> None:
        super().__init__(env)
        check_gvf_matches_env(model, env)
        self.model = model.eval()

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Resets and predicts."""
        observation, info = self.env.reset(**kwargs)
        info["psi"] = self.model.predict(observation).astype(np.float32)
        return observation, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Steps and predicts."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        info["psi"] = self.model.predict(observation).astype(np.float32)
        return observation, float(reward), terminated, truncated, info


class StateWrapper(gym.Wrapper):
    """Observation [features / their scale, F_t / Franka's torque limits] of a state provider, float32.

    Args:
        env: The peg-in-hole env, wrapped in a :class:`PsiWrapper` if the provider reads psi.
        provider: The representation (:mod:`cfpred.rl.states`).
        include_force: Append the joint torques F_t (False: the paper's ablation without force).
    """

    def __init__(self, env: gym.Env, provider: StateProvider, include_force: bool = True) -> None:
        super().__init__(env)
        self.state_provider = provider
        self.include_force = include_force
        self.torque_scale = JOINT_TORQUE_LIMITS.astype(np.float32)
        size = provider.size + (len(self.torque_scale) if include_force else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.last_observation: dict[str, np.ndarray] | None = None

    def policy_state(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The policy's state of one step, or of a batch (arrays with a leading batch axis)."""
        parts = [self.state_provider.features(observation, info)]
        if self.include_force:
            parts.append(np.asarray(observation["torques"]) / self.torque_scale)
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets the env and returns the state."""
        observation, info = self.env.reset(**kwargs)
        self.last_observation = observation  # the raw Dict (image included), e.g. for videos
        return self.policy_state(observation, info), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps the env and returns the state."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.last_observation = observation
        return self.policy_state(observation, info), float(reward), terminated, truncated, info


class RewardWrapper(gym.Wrapper):
    """Replaces the env's reward by a reward provider's; the provider's terms go into ``info``.

    Args:
        env: The peg-in-hole env, wrapped in a :class:`PsiWrapper` if the provider reads psi.
        provider: The reward (:mod:`cfpred.rl.rewards`).
    """

    def __init__(self, env: gym.Env, provider: RewardProvider) -> None:
        super().__init__(env)
        self.reward_provider = provider

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Steps and replaces the reward.

        Raises:
            RuntimeError: the info lacks what the reward reads (psi without a :class:`PsiWrapper`).
        """
        observation, _, terminated, truncated, info = self.env.step(action)
        provider = self.reward_provider
        if "policy_state" in provider.info_keys:
            info["policy_state"] = observation
        missing = [key for key in provider.info_keys if key not in info]
        if missing:
            raise RuntimeError(f"{type(provider).__name__} needs info {missing}: wrap the env in a PsiWrapper")
        info.update({name: float(value) for name, value in provider.terms(info).items()})
        return observation, float(provider.rewards(info, np.asarray(truncated))), terminated, truncated, info


class StopPenaltyWrapper(gym.Wrapper):
    """Makes a robot's safety stop or reflex a failure: reward -``penalty`` and a terminal step.

    The robot env truncates an episode at a stop, after the arm has lifted out of contact, so a learner
    bootstraps from the lifted arm's state: the stop costs the policy only the way back. A terminal step with
    a penalty says instead that the contact which tripped the stop is what failed, as the paper's terminal
    reward says of an episode that runs out of time (-10). A step that is also a success stays a success.

    Args:
        env: The robot's policy env, after :class:`RewardWrapper`.
        penalty: The failure's cost, >= 0 (``PolicyTrainConfig.stop_penalty``).
    """

    def __init__(self, env: gym.Env, penalty: float) -> None:
        super().__init__(env)
        self.penalty = penalty

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steps; a stop without success becomes a failure (:func:`~cfpred.rl.rewards.stops_as_failures`)."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        stopped = any(info.get(key) is not None for key in ROBOT_STOP_KEYS)  # the env's reason, or None
        new_reward, new_terminated, new_truncated = stops_as_failures(
            np.asarray(reward, float), np.asarray(terminated), np.asarray(truncated), np.asarray(stopped), self.penalty
        )
        return observation, float(new_reward), bool(new_terminated), bool(new_truncated), info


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


class InterventionWrapper(gym.Wrapper):
    """While the operator moves the input device, its twist replaces the policy's action (HIL-SERL's
    interventions): turned into joint velocities at the arm's current joints
    (:func:`~cfpred.robot.interventions.twist_to_joint_velocities`), then into the policy's action units and
    scaled down together when a joint would leave the policy's box (the direction is kept). The step's
    ``info["operator_action"]`` is the action sent, so that the replay buffer stores what the arm did. With
    ``accepting`` False (the trainer's evaluations, which measure the policy alone) the device is not read.

    Args:
        env: The policy's env (:func:`make_online_env`'s chain up to the action scale) on a robot env,
            whose ``kinematics`` give the Jacobian and whose raw ``last_observation`` the joints.
        source: The operator's input device (closed with the env).
        joint_velocity_per_unit: Joint velocity (rad/s, per joint) of one unit of the policy's action.
    """

    def __init__(self, env: gym.Env, source: Any, joint_velocity_per_unit: np.ndarray) -> None:
        super().__init__(env)
        self.source = source
        self.joint_velocity_per_unit = np.asarray(joint_velocity_per_unit, dtype=float)
        self.kinematics = env.get_wrapper_attr("kinematics")
        self.accepting = True

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steps with the operator's action when the device is moved, else with the policy's."""
        twist = self.source.read() if self.accepting else None
        if twist is None:
            return self.env.step(action)
        joints = self.env.get_wrapper_attr("last_observation")["joints"]
        _, jacobian = self.kinematics.ee_transform_and_jacobian(joints)
        operator = twist_to_joint_velocities(twist, jacobian) / self.joint_velocity_per_unit
        operator = (operator / max(1.0, float(np.abs(operator).max()))).astype(np.float32)
        observation, reward, terminated, truncated, info = self.env.step(operator)
        return observation, reward, terminated, truncated, {**info, "operator_action": operator}

    def close(self) -> None:
        """Closes the env, then the device."""
        try:
            super().close()
        finally:
            self.source.close()


class WorkcellEnv(gym.Wrapper):
    """The real robot's env with the cell it runs in (``get_wrapper_attr("workcell")``, a
    :class:`~cfpred.robot.cells.RobotCell`), for the experimenter's part of the protocol: the grasp
    schedule's re-grasps, and the robot time its driver counts."""

    def __init__(self, env: gym.Env, workcell: Any) -> None:
        super().__init__(env)
        self.workcell = workcell

    def close(self) -> None:
        """Closes the env and the cell (the arm stopped, the camera and renderers released)."""
        super().close()
        self.workcell.close()


def robot_env(config: PolicyTrainConfig, image_size: int, needs: set[str]) -> gym.Env:
    """``PegInHoleRealEnv`` in the run's cell (:func:`cfpred.robot.cells.open_cell`: the simulated workcell
    at the centre slot and the nominal grasp, or the Franka), with the run's taught target, success
    classifiers and (simulated) torque noise.

    Raises:
        ValueError: the state or the reward reads what a real robot does not report (the oracle's poses).
        TargetError, RepresentationError: a missing or damaged target file or classifier (checked before the
            robot is touched).
        ImportError, RobotFault: the Franka's libraries are missing or no Franka answers.
    """
    from pathlib import Path

    from cfpred.envs.peg_in_hole_real import INFO_KEYS, PegInHoleRealEnv
    from cfpred.representations.success_classifiers import ClassifierPair
    from cfpred.robot.cells import open_cell
    from cfpred.robot.safety import SafetyLimits
    from cfpred.robot.simulated import TorqueNoise
    from cfpred.robot.target import TaughtTarget

    privileged = sorted(needs - set(INFO_KEYS) - {"psi", "policy_state"})
    if privileged:
        raise ValueError(
            f"state {config.state!r} with reward {config.reward!r} reads {privileged}, which only the simulator "
            "knows: a robot run takes the auxiliary, terminal or VICE reward"
        )
    assert config.robot is not None and config.target is not None and config.success_classifiers is not None
    classifiers = Path(config.success_classifiers)
    detector = ClassifierPair(classifiers / "first", classifiers / "second")
    target = TaughtTarget.load(config.target).require_robot(config.robot)
    noise = TorqueNoise(config.torque_noise_std, (config.torque_bias,))
    safety = SafetyLimits.with_torque_thresholds(config.torque_thresholds)
    cell = open_cell(
        config.robot,
        image_size,
        host=config.robot_host,
        camera=config.camera,
        torque_noise=noise,
        torque_thresholds=safety.torque_thresholds,
        seed=config.seed,
        grasp_width=config.grasp_width,
    )
    env: gym.Env = PegInHoleRealEnv(
        cell.driver,
        cell.camera,
        target,
        detector,
        image_size=image_size,
        safety=safety,
        success_frames=config.success_frames,
        success_review=cell.review_success if config.review_success else None,
        review_below=config.review_below,
        missed_success=cell.missed_success if config.success_key else None,
    )
    if config.live_view is not None:
        from cfpred.robot.live_view import LiveView, LiveViewWrapper

        try:
            env = LiveViewWrapper(env, LiveView(config.live_view))
        except BaseException:
            cell.close()  # the arm and camera are open already
            raise
    return WorkcellEnv(env, cell)


def _take_data_env_settings(options: dict[str, Any], data_env_kwargs: Mapping[str, Any]) -> None:
    """Adds to the online env's ``options`` the settings of the env the GVF's data came from.

    Raises:
        GVFModelError: an option contradicts them (a GVF trained on a fixed slot met with random slots, say).
    """
    for key, value in data_env_kwargs.items():
        if key in options and options[key] != value:
            raise GVFModelError(
                f"the GVF was trained on data of an env with {key}={value!r} and this run asks for "
                f"{key}={options[key]!r}: train the GVF on data of the run's env (cfpred collect) or drop the option"
            )
        options.setdefault(key, value)


def make_online_env(config: PolicyTrainConfig, gvf: GVFModel | None, **env_kwargs: Any) -> gym.Env:
    """The policy's env of a run: peg-in-hole with its time limit -> psi (if needed) -> state -> reward ->
    stop penalty (if set) -> action scale.

    The env renders images only when the state or the reward needs them (through psi or directly).

    Args:
        config: The run's state, reward, force and action scale, and ``env_kwargs`` of the peg-in-hole env.
        gvf: The frozen GVF model; None when neither the state nor the reward reads psi.
        **env_kwargs: More arguments of ``PegInHoleEnv`` (e.g. ``render_mode``), over ``config.env_kwargs``.

    Raises:
        ValueError: the state or the reward needs the GVF and ``gvf`` is None.
        GVFModelError: the run's env options contradict those of the env the GVF's data came from (its
            image size, the slot's randomisation).
    """
    from cfpred.envs import MAX_EPISODE_STEPS

    state, reward = build_state(config, gvf), build_reward(config)
    psi_model: GVFModel | None = None
    if state.needs_psi or reward.needs_psi:
        if gvf is None:
            raise ValueError(f"state {config.state!r} with reward {config.reward!r} needs a GVF model (--gvf)")
        psi_model = gvf
    gvf_size = psi_model.image_size if psi_model is not None else None
    if gvf_size is not None and state.image_size is not None and gvf_size != state.image_size:
        raise ValueError(
            f"the GVF sees {gvf_size} x {gvf_size} images and the state's model "
            f"{state.image_size} x {state.image_size}: train them on one image size"
        )
    if config.robot is not None:
        size = gvf_size or state.image_size or IMAGE_SIZE
        base: gym.Env = robot_env(config, size, needs=set(state.info_keys) | set(reward.info_keys))
    else:
        options = {**config.env_kwargs, **env_kwargs}
        if psi_model is not None:
            _take_data_env_settings(options, psi_model.data_env_kwargs)
        image_size = gvf_size or state.image_size
        if image_size is not None:
            options.setdefault("image_size", image_size)
        options.setdefault("observe_image", psi_model is not None or state.needs_image)
        base = PegInHoleEnv(**options)
    env: gym.Env = gym.wrappers.TimeLimit(base, MAX_EPISODE_STEPS)
    if psi_model is not None:
        env = PsiWrapper(env, psi_model)
    env = RewardWrapper(StateWrapper(env, state, config.include_force), reward)
    if config.stop_penalty is not None:
        env = StopPenaltyWrapper(env, config.stop_penalty)
    env = ScaledActionWrapper(env, config.action_scale)
    if config.intervention is None:
        return env
    per_unit = config.action_scale * np.asarray(env.get_wrapper_attr("velocity_scale"))
    try:
        return InterventionWrapper(env, interventions.open_intervention(config.intervention), per_unit)
    except BaseException:
        env.close()  # the arm and camera are open already
        raise
