"""Random-action controller: temporally correlated joint velocities (or i.i.d. uniform)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cfpred.controllers.base import Controller
from cfpred.controllers.distributions import BoxActionDistribution


class RandomController(Controller):
    """Keeps the previous action with a small Gaussian perturbation, re-drawing it uniformly now and then.

    At each step the action is drawn from
    ``redraw_probability * U(B) + (1 - redraw_probability) * TruncN(prev_action, perturbation_std^2 I)`` on
    the box B = [-max_action, max_action]^7, so its data contains long stretches of "keep doing what you
    did", which is what the paper's prediction demon asks about. With ``iid=True`` every action is uniform.

    Args:
        redraw_probability: Per-step probability of a fresh uniform action.
        perturbation_std: Standard deviation of the per-step perturbation (normalised action units).
        max_action: Half-width of the box actions are drawn from (normalised units). Below 1 keeps the arm
            near where it started, as a random exploration controller on a real arm would.
        iid: Draw every action uniformly and independently instead.
        seed: Seed of the controller's generator.
    """

    def __init__(
        self,
        redraw_probability: float = 0.1,
        perturbation_std: float = 0.05,
        max_action: float = 1.0,
        iid: bool = False,
        seed: int | None = None,
    ) -> None:
        super().__init__(seed)
        if not 0 < max_action <= 1:
            raise ValueError(f"max_action must be in (0, 1], got {max_action!r}")
        self.max_action = max_action
        if not 0.0 < redraw_probability <= 1.0:
            raise ValueError(f"redraw_probability must be in (0, 1], got {redraw_probability!r}")
        if not perturbation_std > 0:
            raise ValueError(f"perturbation_std must be positive, got {perturbation_std!r}")
        self.redraw_probability = 1.0 if iid else redraw_probability
        self.perturbation_std = perturbation_std

    def action_distribution(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> BoxActionDistribution:
        """Uniform after reset (previous action zero), then the sticky mixture around the previous action."""
        previous = np.clip(np.asarray(observation["prev_action"], dtype=float), -self.max_action, self.max_action)
        weight = 1.0 if not np.any(previous) else self.redraw_probability
        return BoxActionDistribution(previous, self.perturbation_std, uniform_weight=weight, bound=self.max_action)
