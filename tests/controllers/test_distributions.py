"""The action distributions' densities are exact and their samples follow them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpred.controllers.distributions import BoxActionDistribution


def _integrate_1d(distribution: BoxActionDistribution, points: int = 20001) -> float:
    grid = np.linspace(-distribution.bound, distribution.bound, points)
    density = np.exp([distribution.log_prob(np.array([x])) for x in grid])
    return float(np.trapezoid(density, grid))


@pytest.mark.parametrize("mean, std, weight", [(0.0, 0.1, 0.0), (0.9, 0.3, 0.0), (-0.5, 0.05, 0.3), (0.2, 1.0, 1.0)])
def test_density_integrates_to_one_on_the_box(mean, std, weight) -> None:
    distribution = BoxActionDistribution(np.array([mean]), std, uniform_weight=weight)
    assert _integrate_1d(distribution) == pytest.approx(1.0, abs=2e-3)


def test_density_integrates_to_one_on_a_smaller_box() -> None:
    distribution = BoxActionDistribution(np.array([0.15]), 0.05, uniform_weight=0.1, bound=0.2)
    assert _integrate_1d(distribution) == pytest.approx(1.0, abs=2e-3)
    assert distribution.log_prob(np.array([0.3])) == -math.inf
    samples = np.array([distribution.sample(np.random.default_rng(i))[0] for i in range(500)])
    assert np.all(np.abs(samples) <= 0.2)


def test_samples_follow_the_density() -> None:
    distribution = BoxActionDistribution(np.array([0.8]), 0.3, uniform_weight=0.2)
    rng = np.random.default_rng(0)
    samples = np.array([distribution.sample(rng)[0] for _ in range(20000)])
    assert np.all(np.abs(samples) <= 1)
    histogram, edges = np.histogram(samples, bins=20, range=(-1, 1), density=True)
    centres = (edges[:-1] + edges[1:]) / 2
    expected = np.exp([distribution.log_prob(np.array([c])) for c in centres])
    np.testing.assert_allclose(histogram, expected, rtol=0.12, atol=0.03)


def test_multivariate_density_is_product_of_components() -> None:
    mean = np.array([0.1, -0.3, 0.7])
    joint = BoxActionDistribution(mean, 0.2)
    action = np.array([0.0, -0.1, 0.95])
    components = sum(BoxActionDistribution(mean[i : i + 1], 0.2).log_prob(action[i : i + 1]) for i in range(3))
    assert joint.log_prob(action) == pytest.approx(components)


def test_uniform_density_and_outside_the_box() -> None:
    distribution = BoxActionDistribution(np.zeros(7), 0.1, uniform_weight=1.0)
    assert distribution.log_prob(np.zeros(7)) == pytest.approx(-7 * math.log(2))
    assert distribution.log_prob(np.full(7, 1.5)) == -math.inf


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mean": np.array([2.0]), "std": 0.1}, "mean"),
        ({"mean": np.array([0.0]), "std": 0.0}, "std"),
        ({"mean": np.array([0.0]), "std": 0.1, "uniform_weight": 1.5}, "uniform_weight"),
    ],
)
def test_bad_parameters_raise(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        BoxActionDistribution(**kwargs)


def test_wrong_action_shape_raises() -> None:
    with pytest.raises(ValueError, match="shape"):
        BoxActionDistribution(np.zeros(7), 0.1).log_prob(np.zeros(6))
