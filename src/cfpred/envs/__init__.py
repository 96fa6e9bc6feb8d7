"""Gymnasium environments of cfpred and their registration."""

from __future__ import annotations

import gymnasium as gym

from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.task import MAX_EPISODE_STEPS, PEG_IN_HOLE_ID

ENV_IDS: tuple[str, ...] = (PEG_IN_HOLE_ID,)
"""Every registered environment id; tests parametrise over this."""


def register_envs() -> None:
    """Registers cfpred's environments with Gymnasium (idempotent)."""
    if PEG_IN_HOLE_ID not in gym.registry:
        gym.register(
            id=PEG_IN_HOLE_ID,
            entry_point="cfpred.envs.peg_in_hole:PegInHoleEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "PEG_IN_HOLE_ID", "PegInHoleEnv", "register_envs"]
