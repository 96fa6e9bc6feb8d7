"""The operator's replay buffer: a fixed share of every minibatch from the operator's transitions, spread over
the sample, and SB3's own sampling, draw for draw, until the operator acts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.buffers import ReplayBuffer

from cfpred.rl.operator_buffer import OperatorReplayBuffer

SPACES = (gym.spaces.Box(-1, 1, (3,), np.float32), gym.spaces.Box(-1, 1, (2,), np.float32))


def _fill(buffer: ReplayBuffer, steps: int, operator_steps: set[int]) -> None:
    """Steps whose reward is their index, so that a sample says which rows it drew."""
    for i in range(steps):
        buffer.add(
            np.full((1, 3), i, np.float32),
            np.full((1, 3), i + 1, np.float32),
            np.zeros((1, 2), np.float32),
            np.array([float(i)]),
            np.array([False]),
            [{"operator": i in operator_steps}],
        )


def test_without_operator_steps_it_samples_as_sb3s_buffer() -> None:
    plain, marked = (
        ReplayBuffer(100, *SPACES, device="cpu"),
        OperatorReplayBuffer(100, *SPACES, device="cpu", operator_fraction=0.5),
    )
    for buffer in (plain, marked):
        _fill(buffer, 60, set())
    np.random.seed(3)
    expected = plain.sample(32).rewards.numpy()
    np.random.seed(3)
    np.testing.assert_array_equal(marked.sample(32).rewards.numpy(), expected)
    assert marked.operator_count() == 0


def test_each_minibatch_holds_its_share_of_the_operators_steps() -> None:
    operator_steps = {5, 17, 40}
    buffer = OperatorReplayBuffer(100, *SPACES, device="cpu", operator_fraction=0.5)
    _fill(buffer, 60, operator_steps)
    assert buffer.operator_count() == 3
    np.random.seed(0)
    rows = buffer.sample(4 * 16).rewards.numpy().ravel().astype(int)  # four gradient steps' minibatches of 16
    for batch in rows.reshape(4, 16):
        assert set(batch[::2]) <= operator_steps  # every second row is the operator's
        assert sum(row in operator_steps for row in batch) >= 8
    assert set(rows[::2]) == operator_steps  # all three drawn over 32 rows


def test_a_fraction_outside_zero_to_one_is_refused() -> None:
    with pytest.raises(ValueError, match=r"operator_fraction must be in \[0, 1\)"):
        OperatorReplayBuffer(10, *SPACES, device="cpu", operator_fraction=1.0)
