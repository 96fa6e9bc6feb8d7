"""Interval estimates over seeds, from rliable (Agarwal et al. 2021, "Deep reinforcement learning at the
edge of the statistical precipice"): its stratified bootstrap, which for one task resamples the seeds of
each arm, with the mean, the interquartile mean (IQM) and the probability of improvement it recommends.

Each estimate is reproducible: the bootstrap draws from a generator seeded by the caller's seed and the
estimate's name (:func:`cfpred.seeding.stream_seed`). rliable 1.2.0's bootstrap of two arms
(``StratifiedIndependentBootstrap``) draws from NumPy's global generator whatever ``random_state`` it is
given, so :func:`_estimate` seeds that generator for the call and puts its state back after.
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from collections.abc import Callable, Iterator

import numpy as np

from cfpred.seeding import stream_seed

RESAMPLES = 2_000
"""Bootstrap resamples per estimate (rliable's examples use 2,000 to 50,000)."""
CONFIDENCE = 0.95
"""The intervals' coverage."""


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A point estimate and its interval."""

    point: float
    low: float
    high: float

    def text(self, digits: int = 2) -> str:
        """``"0.75 [0.74, 0.77]"``."""
        return f"{self.point:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@contextlib.contextmanager
def _global_numpy_seed(seed: int) -> Iterator[None]:
    """NumPy's global generator seeded with ``seed`` inside, its state as before outside."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _estimate(
    scores: np.ndarray | tuple[np.ndarray, np.ndarray],
    function: Callable[..., np.ndarray],
    seed: int,
    name: str,
) -> tuple[np.ndarray, np.ndarray]:
    """rliable's point estimates and (2, K) percentile intervals of ``function`` over the seeds of
    ``scores`` (a (seeds, 1) array, or two of them resampled independently)."""
    from rliable import library

    draw_seed = stream_seed(seed, name)
    with _global_numpy_seed(draw_seed), warnings.catch_warnings():
        # arch, under rliable, asks for a Generator where rliable passes a RandomState: a deprecation note.
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        points, intervals = library.get_interval_estimates(
            {name: scores},
            function,
            reps=RESAMPLES,
            confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(draw_seed),
        )
    return np.asarray(points[name], np.float64), np.asarray(intervals[name], np.float64)


def _runs(values: np.ndarray) -> np.ndarray:
    """One value per seed as rliable's (runs, tasks) score matrix of one task."""
    values = np.asarray(values, np.float64)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"need one value per seed (a non-empty 1-D array), got shape {values.shape}")
    return values[:, None]


def mean_and_iqm(values: np.ndarray, seed: int, name: str) -> dict[str, Estimate]:
    """The mean and the IQM of one value per seed, with their intervals."""
    from rliable import metrics

    points, intervals = _estimate(
        _runs(values),
        lambda scores: np.array([metrics.aggregate_mean(scores), metrics.aggregate_iqm(scores)]),
        seed,
        name,
    )
    return {
        key: Estimate(float(points[i]), float(intervals[0, i]), float(intervals[1, i]))
        for i, key in enumerate(("mean", "iqm"))
    }


def difference_of_means(method: np.ndarray, baseline: np.ndarray, seed: int, name: str) -> Estimate:
    """mean(method) - mean(baseline) over their seeds, each arm's seeds resampled independently."""
    points, intervals = _estimate(
        (_runs(method), _runs(baseline)), lambda a, b: np.array([a.mean() - b.mean()]), seed, name
    )
    return Estimate(float(points[0]), float(intervals[0, 0]), float(intervals[1, 0]))


def probability_of_improvement(method: np.ndarray, baseline: np.ndarray, seed: int, name: str) -> Estimate:
    """P(a run of ``method`` scores above a run of ``baseline``, ties counting half), rliable's."""
    from rliable import metrics

    points, intervals = _estimate(
        (_runs(method), _runs(baseline)),
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        seed,
        name,
    )
    return Estimate(float(points[0]), float(intervals[0, 0]), float(intervals[1, 0]))


def mean_curve(curves: np.ndarray, seed: int, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mean over seeds of curves (seeds, points) and its pointwise interval: (mean, low, high)."""
    curves = np.asarray(curves, np.float64)
    points, intervals = _estimate(curves[:, None, :], lambda scores: scores.mean(axis=(0, 1)), seed, name)
    return points, intervals[0], intervals[1]
