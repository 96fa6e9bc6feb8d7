"""The sum tree draws items in proportion to their priorities."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.gvf.buffer import SumTree, effective_sample_size


def test_draws_follow_priorities() -> None:
    priorities = np.array([1.0, 0.0, 3.0, 6.0, 0.5, 0.0, 2.5])
    tree = SumTree(len(priorities))
    tree.set_all(priorities)
    draws = tree.sample(200_000, np.random.default_rng(0))
    frequencies = np.bincount(draws, minlength=len(priorities)) / len(draws)
    np.testing.assert_allclose(frequencies, priorities / priorities.sum(), atol=0.005)
    assert frequencies[1] == 0 and frequencies[5] == 0


def test_updates_keep_the_sums_right() -> None:
    rng = np.random.default_rng(1)
    tree = SumTree(1000)
    priorities = rng.uniform(0, 1, 1000)
    tree.set_all(priorities)
    index = rng.choice(1000, 50, replace=False)
    priorities[index] = rng.uniform(0, 10, 50)
    tree.update(index, priorities[index])
    assert tree.total == pytest.approx(priorities.sum())
    np.testing.assert_array_equal(tree.priorities, priorities)
    draws = tree.sample(100_000, rng)
    heavy = np.argmax(priorities)
    assert np.mean(draws == heavy) == pytest.approx(priorities[heavy] / priorities.sum(), abs=0.004)


def test_single_item_tree() -> None:
    tree = SumTree(1)
    tree.update(np.array([0]), np.array([2.0]))
    assert tree.total == 2.0
    np.testing.assert_array_equal(tree.sample(5, np.random.default_rng(0)), np.zeros(5))


def test_bad_priorities_and_empty_tree_raise() -> None:
    tree = SumTree(3)
    with pytest.raises(ValueError, match="non-negative"):
        tree.update(np.array([0]), np.array([-1.0]))
    with pytest.raises(ValueError, match="zero"):
        tree.sample(1, np.random.default_rng(0))


def test_effective_sample_size() -> None:
    assert effective_sample_size(np.ones(10)) == pytest.approx(1.0)
    assert effective_sample_size(np.array([1.0, 0, 0, 0])) == pytest.approx(0.25)
