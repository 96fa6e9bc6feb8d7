"""A collection's plan: which controller drives each episode, and for how many steps at most.

Without a budget the plan is fixed in advance (:meth:`CollectionConfig.controller_names`); under a transition
budget per controller each episode is drawn from its own seeded stream and kept within what the budgets have
left, so the plan unfolds as the episodes before it are collected (their shards say how long they were).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from cfpred.controllers.base import Controller
from cfpred.controllers.factory import make_controller
from cfpred.controllers.settings import ControllerName
from cfpred.data.config import CollectionConfig
from cfpred.data.shards import read_shard, shard_path
from cfpred.seeding import stream_seed

BUDGET_CONTROLLERS: tuple[ControllerName, ...] = ("pbvs", "random")
"""The controllers that share a transition budget (the paper's two)."""
COLLECTION_ORDER = "collection-order"
"""The random stream (:mod:`cfpred.seeding`) of each episode's controller under a transition budget."""


@dataclasses.dataclass(frozen=True)
class PlannedEpisode:
    """One episode of a collection's plan.

    Attributes:
        index: The episode's index (its env seed is the collection's seed plus it).
        controller: The controller that drives it.
        max_steps: Its step limit (a budget's last episodes are cut at what is left).
        handover_step: Under a transition budget, the step at which PBVS hands over to the random controller
            in a ``pbvs_then_random`` episode, drawn by the plan (so that the budgets can be kept); None when
            the controller draws it itself or does not hand over.
    """

    index: int
    controller: ControllerName
    max_steps: int
    handover_step: int | None = None

    def make_controller(self, config: CollectionConfig) -> Controller:
        """The episode's controller, with ``config``'s settings and the planned handover step."""
        settings = config.controller_settings()
        if self.handover_step is not None:
            settings = dataclasses.replace(settings, handover_steps=(self.handover_step, self.handover_step))
        return make_controller(self.controller, settings)


def episode_plan(
    config: CollectionConfig, shards: Path
) -> Iterator[tuple[PlannedEpisode, dict[ControllerName, int] | None]]:
    """Every episode to collect, in order, each with the transitions its budgets have left before it (None
    without a budget).

    With a transition budget (``config.by_transitions``) the next episode depends on the lengths of those
    before it, read from their shards: the caller writes each episode's shard before asking for the next,
    and a resumed collection replays the same plan from the shards already on disk. A handover episode
    counts its steps before the handover to PBVS's budget and the rest to the random controller's, its
    handover step and step limit chosen so that neither budget is overrun.
    """
    if not config.by_transitions:
        for planned in fixed_plan(config):
            yield planned, None
        return
    left = full_budgets(config)
    index = 0
    while any(count > 0 for count in left.values()):
        planned = planned_episode(config, index, left)
        yield planned, dict(left)
        shard = read_shard(shard_path(shards, index))
        if shard is None:
            raise RuntimeError(f"episode {index}'s shard was not written before the next episode was planned")
        steps = len(shard["actions"])
        if planned.handover_step is None:
            left[planned.controller] -= steps
        else:
            left["pbvs"] -= min(planned.handover_step, steps)
            left["random"] -= max(0, steps - planned.handover_step)
        index += 1


def fixed_plan(config: CollectionConfig) -> list[PlannedEpisode]:
    """The whole plan of a collection without a budget (``config.runs`` episodes), fixed in advance."""
    return [PlannedEpisode(index, name, config.max_steps) for index, name in enumerate(config.controller_names())]


def full_budgets(config: CollectionConfig) -> dict[ControllerName, int]:
    """The transitions each budget controller has left before a budget collection's first episode."""
    return dict.fromkeys(BUDGET_CONTROLLERS, config.transitions_per_controller)


def planned_episode(config: CollectionConfig, index: int, left: Mapping[ControllerName, int]) -> PlannedEpisode:
    """Episode ``index`` of a budget collection whose controllers have ``left`` transitions to go (at least
    one of them some): its controller drawn from its own seeded stream, its limits kept within the budgets.

    While the budgets have a full episode left, the plan of an episode is a function of its index and of
    which budgets are open alone, which is what lets :mod:`cfpred.data.ahead` collect episodes before the
    ones ahead of them are done.
    """
    open_names = [name for name, count in left.items() if count > 0]
    draw = np.random.default_rng(stream_seed(config.seed, COLLECTION_ORDER, index))
    # Drawn only with a handover fraction, so that the paper's plan (none) is the same draw for draw.
    if len(open_names) == 2 and config.handover_fraction > 0 and draw.random() < config.handover_fraction:
        low, high = config.handover_steps
        handover = min(int(draw.integers(low, high + 1)), left["pbvs"])
        return PlannedEpisode(index, "pbvs_then_random", min(config.max_steps, handover + left["random"]), handover)
    name = open_names[int(draw.integers(len(open_names)))]
    return PlannedEpisode(index, name, min(config.max_steps, left[name]))
