"""The one episode loop: reset with a seed, act until the episode ends or a step budget runs out, and show
every step to the caller.

Controller rollouts, data collection, policy training and evaluation, report videos, replays and the
GVF's on-policy states all play their episodes through :func:`run_episode`; what each keeps of a step is
its ``on_step`` callback.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

Policy = Callable[[Any, dict[str, Any]], np.ndarray]
"""(observation, info) -> action: what acts in an episode (a controller, a trained policy, a demon)."""


@dataclasses.dataclass(frozen=True)
class Step:
    """One env step as the loop saw it.

    Attributes:
        index: 0 for the episode's first step.
        observation: The observation the action was chosen on.
        action: The action taken.
        reward: The env's reward.
        next_observation: The observation after the step.
        terminated: Whether the episode ended in a terminal state (success).
        truncated: Whether a time limit ended it.
        info: The step's info.
    """

    index: int
    observation: Any
    action: np.ndarray
    reward: float
    next_observation: Any
    terminated: bool
    truncated: bool
    info: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class Episode:
    """What :func:`run_episode` played.

    Attributes:
        steps: Env steps taken.
        episode_return: Sum of the rewards.
        ended: Whether the episode terminated or was truncated (False: the step budget ran out first).
        info: The last step's info (the reset's when no step was taken).
    """

    steps: int
    episode_return: float
    ended: bool
    info: dict[str, Any]

    @property
    def success(self) -> bool:
        """Whether the episode ended in success (``info["is_success"]`` of its last step)."""
        return self.ended and bool(self.info.get("is_success", False))

    @property
    def ending(self) -> str | None:
        """What ended the episode on a robot's env: its last ``info["ended_by"]`` (``success``, ``torque stop,
        joint N``, ``workspace stop``, ``reflex``, ``overruled``), ``time limit`` when the env did not end it;
        None on envs that do not say (the simulator's)."""
        if "ended_by" not in self.info:
            return None
        return self.info["ended_by"] or "time limit"

    @property
    def review(self) -> str | None:
        """The reviewer's answer to a success call that ended the episode on a robot's env (``confirmed``,
        ``overruled``), ``missed`` for a success the operator called that the detector did not, else None."""
        return self.info.get("review")


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None,
    on_reset: Callable[[Any, dict[str, Any]], None] | None = None,
    on_step: Callable[[Step], None] | None = None,
    max_steps: int | None = None,
) -> Episode:
    """Plays one episode of ``policy`` on ``env`` reset with ``seed``.

    Args:
        env: The env (with its time limit, unless ``max_steps`` bounds the episode).
        policy: Chooses each action from the observation and info.
        seed: Seed of ``env.reset``; None continues the env's generator.
        on_reset: Sees the first observation and info.
        on_step: Sees every step, in order, before the next action is chosen.
        max_steps: Stop after this many steps even if the episode has not ended.

    Returns:
        The episode's length, return, whether it ended, and its last info.
    """
    observation, info = env.reset(seed=seed)
    if on_reset is not None:
        on_reset(observation, info)
    steps, total, ended = 0, 0.0, False
    while not ended and (max_steps is None or steps < max_steps):
        action = policy(observation, info)
        next_observation, reward, terminated, truncated, info = env.step(action)
        reward = float(reward)
        if on_step is not None:
            on_step(Step(steps, observation, action, reward, next_observation, terminated, truncated, info))
        observation, steps, total = next_observation, steps + 1, total + reward
        ended = terminated or truncated
    return Episode(steps, total, ended, info)


def deterministic(agent: Any) -> Policy:
    """The policy of a trained SBX agent without exploration (``agent.predict(..., deterministic=True)``)."""
    return lambda observation, _: agent.predict(observation, deterministic=True)[0]
