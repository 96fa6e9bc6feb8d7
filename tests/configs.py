"""The test suite's policy runs: one small size, so that a test names only what it is about."""

from __future__ import annotations

from typing import Any

from cfpred.rl.config import PolicyTrainConfig

SMALL_RUN: dict[str, Any] = {
    "steps": 200,
    "learning_starts": 100,
    "batch_size": 32,
    "eval_interval": 200,
    "eval_episodes": 1,
    "checkpoint_interval": 100,
    "buffer_size": 1000,
}
"""A run of a few hundred steps on small batches: two checkpoints, one evaluation of one episode."""


def small_run(**settings: Any) -> PolicyTrainConfig:
    """A :data:`SMALL_RUN`-sized ``PolicyTrainConfig`` with ``settings`` (the inputs, and any size it changes)."""
    return PolicyTrainConfig(**{**SMALL_RUN, **settings})
