"""The interface every controller follows."""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from cfpred.controllers.distributions import BoxActionDistribution


class Controller(abc.ABC):
    """A stochastic policy over normalised joint-velocity actions with an exact log-density.

    Subclasses describe their action at a step as a :class:`BoxActionDistribution`; :meth:`act` samples it
    with the controller's own seeded generator.
    """

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        """Starts an episode; reseeds the generator when a seed is given."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    @abc.abstractmethod
    def action_distribution(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> BoxActionDistribution:
        """The distribution this controller draws its action from, given the env's observation and info."""

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> tuple[np.ndarray, float]:
        """Samples an action; returns it (float32) with its log-density under the behaviour policy."""
        distribution = self.action_distribution(observation, info)
        action = distribution.sample(self.rng)
        return action.astype(np.float32), distribution.log_prob(action)
