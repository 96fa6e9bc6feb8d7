"""The online reward: one named provider per reward, chosen by ``PolicyTrainConfig.reward``.

A provider maps a step's info (and whether the time limit cut the episode) to the reward, for one step or
for a batch of them (:mod:`cfpred.rl.prior` rewards a whole dataset with the same method).
:class:`~cfpred.rl.wrappers.RewardWrapper` puts it in place of the env's own.

| name | reward | needs |
|------|--------|-------|
| ``auxiliary`` | success_reward on success, else alpha_t - alpha_offset, alpha_t = exp(-lambda ||psi_t||) | the GVF |
| ``terminal`` | success_reward on success, -success_reward on a failure at the time limit, else 0 | nothing |
| ``oracle`` | a staged dense reward on the simulator's true peg and hole poses (Lee et al. 2019) | the simulator |

A new reward is one subclass of :class:`RewardProvider`, one entry in :data:`REWARDS` and one test. Like
:mod:`cfpred.rl.states`, this module imports neither torch nor gymnasium.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol

import numpy as np

from cfpred.sim.scene import SceneConfig
from cfpred.task import SUCCESS_DEPTH, SUCCESS_TILT


class RewardSettings(Protocol):
    """What a reward provider reads of a run's settings (``PolicyTrainConfig`` has it): named here, not
    imported, so that the config can check its reward's name against :data:`REWARDS`."""

    @property
    def reward(self) -> str: ...
    @property
    def lam(self) -> float: ...
    @property
    def success_reward(self) -> float: ...
    @property
    def alpha_offset(self) -> float: ...


class RewardProvider(abc.ABC):
    """Maps (info, truncated) to the reward, for one step or for a batch.

    Attributes:
        needs_psi: The reward reads ``info["psi"]``, so the env must run the GVF (and render images).
        info_keys: The info entries :meth:`rewards` and :meth:`terms` read.
    """

    needs_psi: ClassVar[bool] = False
    info_keys: ClassVar[tuple[str, ...]] = ("is_success",)
    learns_online: ClassVar[bool] = False
    """The reward is learned during the run (VICE): the trainer drives its updates."""

    @classmethod
    @abc.abstractmethod
    def build(cls, config: RewardSettings) -> RewardProvider:
        """The provider with the run's reward settings."""

    @abc.abstractmethod
    def rewards(self, info: Mapping[str, np.ndarray], truncated: np.ndarray) -> np.ndarray:
        """The rewards of one step (scalars) or of a batch (arrays)."""

    def terms(self, info: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The reward's parts, logged into the step's info under these names (none by default)."""
        return {}


class AuxiliaryReward(RewardProvider):
    """r_t = success_reward if the step succeeds, else alpha_t - alpha_offset, alpha_t = exp(-lambda ||psi_t||).

    Why the offset: success terminates the episode, while a time limit only truncates it (SAC bootstraps
    through it). With the paper's literal r_t = alpha_t in (0, 1] (``alpha_offset=0``), staying near
    psi = 0 without inserting is worth about alpha / (1 - gamma) = 100 at gamma = 0.99, more than any
    success reward of order +10, so SAC learns to hover at the hole (measured: 0 successes in 600 episodes
    even on the true pose; ``docs/results.md``). With ``alpha_offset=1`` every step that does not succeed
    costs 1 - alpha_t >= 0: alpha still ranks states exactly as the paper's does and still pulls exploration
    toward the target, but ending the episode by inserting now beats waiting.

    Args:
        lam: lambda, the scale of ||psi|| in the exponent (``benchmarks/reward_scale.py`` sweeps it).
        success_reward: Reward on success (the paper's terminal setting uses +10).
        alpha_offset: Subtracted from alpha_t on every step that does not succeed; 0 is the paper's literal
            reward.
    """

    needs_psi = True
    info_keys = ("psi", "is_success")

    def __init__(self, lam: float, success_reward: float, alpha_offset: float) -> None:
        if not (np.isfinite(lam) and lam > 0):
            raise ValueError(f"lam must be positive and finite, got {lam}")
        if not np.isfinite(success_reward) or not np.isfinite(alpha_offset):
            raise ValueError(f"success_reward and alpha_offset must be finite, got {success_reward}, {alpha_offset}")
        self.lam, self.success_reward, self.alpha_offset = lam, success_reward, alpha_offset

    @classmethod
    def build(cls, config: RewardSettings) -> AuxiliaryReward:
        """lambda, the success reward and the offset of the run."""
        return cls(config.lam, config.success_reward, config.alpha_offset)

    def alpha_of(self, psi: np.ndarray) -> np.ndarray:
        """alpha_t = exp(-lambda ||psi_t||) for one psi (``(24,)``) or a batch (``(N, 24)``)."""
        return np.exp(-self.lam * np.linalg.norm(psi, axis=-1))

    def rewards(self, info: Mapping[str, np.ndarray], truncated: np.ndarray) -> np.ndarray:
        """success_reward on success, else alpha - alpha_offset."""
        return np.where(info["is_success"], self.success_reward, self.alpha_of(info["psi"]) - self.alpha_offset)

    def terms(self, info: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """alpha_t itself, as ``reward_alpha``."""
        return {"reward_alpha": self.alpha_of(info["psi"])}


class SuccessRewardOnly(RewardProvider):
    """A reward whose one setting is the reward of a success.

    Args:
        success_reward: The reward of a success.
    """

    def __init__(self, success_reward: float) -> None:
        if not np.isfinite(success_reward):
            raise ValueError(f"success_reward must be finite, got {success_reward}")
        self.success_reward = success_reward

    @classmethod
    def build(cls, config: RewardSettings) -> SuccessRewardOnly:
        """The provider with the run's success reward."""
        return cls(config.success_reward)


class TerminalReward(SuccessRewardOnly):
    """The paper's terminal reward: +success_reward on success, -success_reward on a failure, that is an
    episode that reaches the time limit without success (the paper: +10 and -10); 0 on every other step.

    Args:
        success_reward: The reward of a success and, negated, of a failure.
    """

    def rewards(self, info: Mapping[str, np.ndarray], truncated: np.ndarray) -> np.ndarray:
        """+R on success, -R at a time limit without success, else 0."""
        success = np.asarray(info["is_success"], bool)
        return np.where(success, self.success_reward, np.where(truncated, -self.success_reward, 0.0))


def stops_as_failures(
    rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, stopped: np.ndarray, penalty: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps where the robot's safety monitor or a reflex stopped the arm, made failures: reward -``penalty``,
    terminal, not truncated (``PolicyTrainConfig.stop_penalty``); a step that is also a success stays one.

    One rule for the online steps (:class:`~cfpred.rl.wrappers.StopPenaltyWrapper`) and the prior data's
    (:func:`cfpred.rl.prior.prior_transitions`), element-wise over arrays of one shape.

    Returns:
        The rewards, terminated and truncated flags, with the stops changed.
    """
    ended = np.asarray(terminated, bool)
    failed = np.asarray(stopped, bool) & ~ended
    return np.where(failed, -penalty, rewards), ended | failed, np.asarray(truncated, bool) & ~failed


# The stages of Lee et al. 2019 ("Making sense of vision and touch: self-supervised learning of multimodal
# representations for contact-rich tasks", ICRA 2019, arXiv:1810.10191; the paper's oracle reward):
# reaching, alignment above the hole, insertion, completion, each worth more than the one before. Lee et al.
# give the stages' form, not constants for this scene; these are cfpred's:
ORACLE_REACH_SCALE = 10.0
"""1/m: lambda of the reaching stage's tanh; 0.76 of its range at 10 cm, the spread of the start poses."""
ORACLE_ALIGN_RADIUS = SceneConfig.chamfer
"""m: lateral tip error of the alignment and insertion stages: the width of the hole's chamfer in the default
scene, within which a peg pressed down is guided into the hole."""
ORACLE_ALIGN_TILT = SUCCESS_TILT
"""rad: tilt that costs the alignment stage its full range: the env's success tilt."""
ORACLE_INSERT_DEPTH = SUCCESS_DEPTH
"""m: depth at which the insertion stage's reward stops growing: the env's default ``success_depth``."""
ORACLE_TOP = 6.0
"""The staged reward's highest value short of success (full insertion), subtracted before scaling."""


class OracleReward(SuccessRewardOnly):
    """A staged dense reward from the simulator's true peg and hole poses, after Lee et al. 2019.

    With the peg tip's lateral error ``l`` from the hole's axis, its depth ``d`` below the entrance
    (negative above) and its tilt ``theta`` from the axis, the stages are:

    - reaching (``l > ORACLE_ALIGN_RADIUS``): 1 - (tanh(k ||(l, min(d, 0))||) + tanh(k l)) / 2, in (0, 1];
    - alignment (``l <= ORACLE_ALIGN_RADIUS``, above the entrance): 2 - ((l / radius)^2 + min(theta /
      ORACLE_ALIGN_TILT, 1)^2) / 2, in [1, 2]. The tilt term is cfpred's: Lee et al.'s peg kept its
      orientation, ours is driven by joint velocities and must be turned upright;
    - insertion (aligned and below the entrance): 4 + 2 min(d / ORACLE_INSERT_DEPTH, 1), in [4, 6];
    - completion: ``success_reward`` (+10), which ends the episode.

    Short of success, the staged value r is paid as (r - 6) / 6, in [-1, 0]: every step that does not
    succeed costs, for the reason :class:`AuxiliaryReward` subtracts its offset (a positive reward per step
    makes hovering at the hole worth more to SAC than inserting), and on the scale of alpha - 1.

    Args:
        success_reward: The completion stage's reward.
    """

    info_keys = ("is_success", "lateral_error", "insertion_depth", "tilt_error")

    @staticmethod
    def staged(info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The staged value short of success, in (0, 6]."""
        lateral = np.asarray(info["lateral_error"], np.float64)
        depth = np.asarray(info["insertion_depth"], np.float64)
        tilt = np.asarray(info["tilt_error"], np.float64)
        to_entrance = np.hypot(lateral, np.minimum(depth, 0.0))
        reach = 1.0 - (np.tanh(ORACLE_REACH_SCALE * to_entrance) + np.tanh(ORACLE_REACH_SCALE * lateral)) / 2
        align = 2.0 - ((lateral / ORACLE_ALIGN_RADIUS) ** 2 + np.minimum(tilt / ORACLE_ALIGN_TILT, 1.0) ** 2) / 2
        insert = 4.0 + 2.0 * np.minimum(depth / ORACLE_INSERT_DEPTH, 1.0)
        aligned = lateral <= ORACLE_ALIGN_RADIUS
        return np.where(aligned & (depth > 0), insert, np.where(aligned, align, reach))

    def rewards(self, info: Mapping[str, np.ndarray], truncated: np.ndarray) -> np.ndarray:
        """success_reward on success, else (staged - 6) / 6."""
        return np.where(info["is_success"], self.success_reward, (self.staged(info) - ORACLE_TOP) / ORACLE_TOP)

    def terms(self, info: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The staged value, as ``reward_stage``."""
        return {"reward_stage": self.staged(info)}


VICE_TERM = "reward_vice_log_d"
"""The info entry of VICE's log D(s') on a step."""


class ViceReward(SuccessRewardOnly):
    """VICE's learned reward (Fu et al. 2018, as R3L uses it; the paper's Fig. 4 B and C): success_reward
    on success, else log D(s') of an online success classifier on the policy's next state (``info``'s
    ``policy_state``, which the reward wrapper adds), in [-10, 0].

    The classifier (``cfpred.rl.vice``) is trained during the run by the trainer, which attaches it here
    (:meth:`attach`) and relabels the replay buffer after each update.

    Args:
        success_reward: The reward of a success.
    """

    info_keys = ("is_success", "policy_state")
    learns_online = True

    def __init__(self, success_reward: float) -> None:
        super().__init__(success_reward)
        self.classifier: Any = None

    def attach(self, classifier: Any) -> None:
        """The run's classifier (``cfpred.rl.vice.SuccessClassifier``), shared by its envs' providers."""
        self.classifier = classifier

    def log_success(self, states: np.ndarray) -> np.ndarray:
        """log D(s) of one state or a batch.

        Raises:
            RuntimeError: no classifier is attached (a run's trainer attaches it).
        """
        if self.classifier is None:
            raise RuntimeError("the VICE reward has no classifier: the policy trainer attaches one")
        return self.classifier.log_success(np.asarray(states))

    def rewards(self, info: Mapping[str, np.ndarray], truncated: np.ndarray) -> np.ndarray:
        """success_reward on success, else log D(s') (the step's ``reward_vice_log_d`` term when the reward
        wrapper has put it into ``info`` already, so that the classifier runs once per step)."""
        log_d = info[VICE_TERM] if VICE_TERM in info else self.log_success(info["policy_state"])
        return np.where(info["is_success"], self.success_reward, log_d)

    def terms(self, info: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """log D(s'), as ``reward_vice_log_d``."""
        return {VICE_TERM: self.log_success(info["policy_state"])}


REWARDS: dict[str, type[RewardProvider]] = {
    "auxiliary": AuxiliaryReward,
    "terminal": TerminalReward,
    "oracle": OracleReward,
    "vice": ViceReward,
}
"""Every reward by its name in ``PolicyTrainConfig.reward`` and ``--reward``."""


def build_reward(config: RewardSettings) -> RewardProvider:
    """The provider of ``config.reward`` with the run's settings.

    Raises:
        ValueError: an unknown name (the config refuses one already) or bad settings.
    """
    if config.reward not in REWARDS:
        raise ValueError(f"unknown reward {config.reward!r}; choose one of {', '.join(REWARDS)}")
    return REWARDS[config.reward].build(config)
