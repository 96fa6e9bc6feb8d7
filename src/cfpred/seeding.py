"""Named random streams: every random draw of a run comes from its seed and the stream's name.

Two streams of one seed never share draws (training episodes, evaluation episodes, warm-up actions, ...),
and a new stream needs no offset chosen by hand. The derivation is NumPy's ``SeedSequence`` (a hash of the
seed, the stream's name and the index), so it is the same on every machine and NumPy version that keeps
``SeedSequence`` stable.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream_seed(seed: int, stream: str, index: int = 0) -> int:
    """The 32-bit seed of draw ``index`` of the stream named ``stream`` of the run seeded ``seed``.

    Raises:
        ValueError: ``seed`` or ``index`` is negative.
    """
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be >= 0, got seed {seed} and index {index}")
    entropy = [int(seed), zlib.crc32(stream.encode()), int(index)]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def stream_rng(seed: int, stream: str) -> np.random.Generator:
    """A generator for the stream named ``stream`` of the run seeded ``seed``."""
    return np.random.default_rng(stream_seed(seed, stream))
