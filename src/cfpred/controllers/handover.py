"""A controller that drives the first part of an episode with one controller and the rest with another."""

from __future__ import annotations

from typing import Any

import numpy as np

from cfpred.controllers.base import Controller
from cfpred.controllers.distributions import BoxActionDistribution


class HandoverController(Controller):
    """Acts as ``first`` for a random number of steps, then as ``second`` until the episode ends.

    The step of the handover is drawn uniformly from ``handover_steps`` (both ends included) at every
    reset, independently of the state, so each action's log-density is exactly that of the controller
    that chose it. Handing PBVS over to the random controller puts random-action data where PBVS brings
    the arm, around the hole, which neither controller alone covers: PBVS passes through in a few
    steps on a straight path, and the random controller rarely gets there.

    Args:
        first: The controller of steps ``0 .. handover - 1``.
        second: The controller of the steps from ``handover`` on; it sees ``first``'s last action as the
            previous action, so a "keep doing what you did" controller carries that motion on.
        handover_steps: Inclusive range ``(low, high)`` of the handover step, 0 <= low <= high.
        seed: Seed of the generator that draws the handover step and samples the actions.
    """

    def __init__(
        self, first: Controller, second: Controller, handover_steps: tuple[int, int], seed: int | None = None
    ) -> None:
        super().__init__(seed)
        low, high = handover_steps
        if not 0 <= low <= high:
            raise ValueError(f"handover_steps must satisfy 0 <= low <= high, got {handover_steps!r}")
        self.first = first
        self.second = second
        self.handover_steps = (int(low), int(high))
        self.handover = self._draw_handover()
        self.step = 0

    def _draw_handover(self) -> int:
        low, high = self.handover_steps
        return int(self.rng.integers(low, high + 1))

    def reset(self, seed: int | None = None) -> None:
        """Starts an episode: resets both controllers and draws the step of the handover."""
        super().reset(seed)
        self.first.reset(seed)
        self.second.reset(seed)
        self.handover = self._draw_handover()
        self.step = 0

    @property
    def active(self) -> Controller:
        """The controller that chooses the next action."""
        return self.first if self.step < self.handover else self.second

    def action_distribution(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> BoxActionDistribution:
        """The active controller's distribution."""
        return self.active.action_distribution(observation, info)

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> tuple[np.ndarray, float]:
        """Samples the active controller's action and counts the step."""
        action, log_prob = super().act(observation, info)
        self.step += 1
        return action, log_prob
