"""Named random streams: reproducible, distinct per name, seed and index."""

import pytest

from cfpred.seeding import stream_rng, stream_seed


def test_streams_are_reproducible_and_distinct() -> None:
    assert stream_seed(0, "train-episodes", 3) == stream_seed(0, "train-episodes", 3)
    seeds = {
        stream_seed(seed, name, index)
        for seed in (0, 1)
        for name in ("train-episodes", "eval-episodes")
        for index in range(50)
    }
    assert len(seeds) == 200
    assert stream_rng(7, "warmup-actions").uniform() == stream_rng(7, "warmup-actions").uniform()
    assert stream_rng(7, "warmup-actions").uniform() != stream_rng(8, "warmup-actions").uniform()


def test_negative_seeds_are_refused() -> None:
    with pytest.raises(ValueError, match="seed and index must be >= 0"):
        stream_seed(-1, "train-episodes")
