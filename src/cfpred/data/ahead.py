"""A simulator collection on several cores: helper processes collect the episodes the plan will ask for next.

A budget collection's plan (:func:`cfpred.data.plan.planned_episode`) chooses each episode from the
transitions its budgets have left, so from the lengths of the episodes before it; but that choice changes
only where a budget closes or has less than a full episode left. So with ``workers`` processes the
collecting process keeps the episodes whose index is a multiple of ``workers``, and helper ``k`` those that
leave the remainder ``k``, each planned from the budgets the collecting process last reached. The collecting
process takes a helper's episode where its real plan is the one the helper assumed (the file's name says
which), and collects it itself where it is not. Every episode is seeded by its index, so the dataset is the
one a single process collects, array for array (``tests/data/test_collect_ahead.py``).

A helper writes each episode whole (:func:`cfpred.files.atomic_path`) to ``OUT.partial/ahead/``, runs at
most :data:`LOOKAHEAD` episodes beyond the collecting process, and stops when told, or by itself once the
collecting process is gone. A resumed collection keeps the helpers' finished episodes: they are the same.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cfpred.data.plan import BUDGET_CONTROLLERS, PlannedEpisode, fixed_plan, full_budgets, planned_episode
from cfpred.data.shards import run_collection_episode, shard_path, simulator_source, write_shard

if TYPE_CHECKING:
    from cfpred.controllers.settings import ControllerName
    from cfpred.data.config import CollectionConfig

LOOKAHEAD = 4
"""How many episodes beyond the collecting process's a helper may run."""
POLL_SECONDS = 0.005
"""How often the collecting process looks for an episode a helper is still running, and a helper that ran
far enough ahead looks whether it may go on."""


def _file_name(planned: PlannedEpisode) -> str:
    """The file of a helper's episode: its index and the plan it was collected under."""
    return f"episode_{planned.index:05d}.{planned.controller}-{planned.max_steps}-{planned.handover_step}.npz"


def expected_plan(
    config: CollectionConfig, index: int, left: Mapping[ControllerName, int] | None, fixed: Sequence[PlannedEpisode]
) -> PlannedEpisode | None:
    """Episode ``index``'s plan if the budgets have ``left`` transitions before it, or without a budget its
    entry in the ``fixed`` plan (:func:`cfpred.data.plan.fixed_plan`); None where there is no such episode
    (every budget spent, or past the fixed plan's end)."""
    if not config.by_transitions:
        return fixed[index] if index < len(fixed) else None
    assert left is not None, "a budget collection's plan needs the budgets"
    return planned_episode(config, index, left) if any(count > 0 for count in left.values()) else None


def _helper(
    config: CollectionConfig, ahead: Path, shards: Path, first: int, stride: int, shared: dict[str, Any]
) -> None:
    """A helper process's loop over episodes ``first``, ``first + stride``, ...: each planned from the budgets
    the collecting process last published, skipped if collected already, at most :data:`LOOKAHEAD` past the
    collecting process's episode; ``shared["position"]`` is the next index it will look at."""
    parent = os.getppid()
    source = simulator_source(config)
    fixed = [] if config.by_transitions else fixed_plan(config)
    try:
        index = first
        while os.getppid() == parent:
            if index > shared["done"].value + LOOKAHEAD:
                time.sleep(POLL_SECONDS)
                continue
            left = dict(zip(BUDGET_CONTROLLERS, shared["left"])) if config.by_transitions else None
            planned = expected_plan(config, index, left, fixed)
            if planned is None:
                return
            path = ahead / _file_name(planned)
            if not path.exists() and not shard_path(shards, index).exists():
                controller = planned.make_controller(config)
                write_shard(path, run_collection_episode(source, controller, config.seed + index, planned.max_steps))
            index += stride
            shared["position"].value = index
    finally:
        source.env.close()


class EpisodesAhead:
    """The helper processes of one collection (see the module docstring), started at construction.

    Args:
        config: The collection's configuration (a simulator's: a robot has one arm).
        partial: The collection's ``OUT.partial`` directory (its ``shards`` and the helpers' ``ahead``).
        workers: Processes in all, the collecting one included (at least 2).
    """

    def __init__(self, config: CollectionConfig, partial: Path, workers: int) -> None:
        if workers < 2:
            raise ValueError(f"collecting ahead needs 2 workers or more, got {workers}")
        self.config, self.workers = config, workers
        self.ahead = partial / "ahead"
        self.ahead.mkdir(parents=True, exist_ok=True)
        context = multiprocessing.get_context("spawn")  # MuJoCo's renderer and torch are not fork-safe
        self.done = context.Value("q", 0, lock=False)
        self.left = context.Array("q", [full_budgets(config)[name] for name in BUDGET_CONTROLLERS], lock=False)
        self.positions = [context.Value("q", k, lock=False) for k in range(1, workers)]
        self.helpers = [
            context.Process(
                target=_helper,
                args=(config, self.ahead, partial / "shards", k, workers),
                kwargs={"shared": {"done": self.done, "left": self.left, "position": self.positions[k - 1]}},
                daemon=True,
                name=f"cfpred-collect-{k}",
            )
            for k in range(1, workers)
        ]
        for helper in self.helpers:
            helper.start()

    def publish(self, index: int, left: Mapping[ControllerName, int] | None) -> None:
        """Tells the helpers that the collecting process is at episode ``index``, whose budgets have ``left``
        transitions before it (None without a budget): how far they may run ahead, and what to plan from."""
        self.done.value = index
        if left is not None:
            self.left[:] = [left[name] for name in BUDGET_CONTROLLERS]

    def take(self, planned: PlannedEpisode, shard: Path) -> bool:
        """Moves a helper's episode of ``planned`` to ``shard``, waiting while its helper may still be on it;
        False when the collecting process must collect it itself (its index is its own, the helper assumed
        another plan, or the helper stopped). Call :meth:`publish` for the episode first, or a helper held
        back by :data:`LOOKAHEAD` never reaches it."""
        remainder = planned.index % self.workers
        if remainder == 0:
            return False
        path = self.ahead / _file_name(planned)
        helper, position = self.helpers[remainder - 1], self.positions[remainder - 1]
        while not path.exists():
            if position.value > planned.index or not helper.is_alive():  # it went past, or stopped
                if not path.exists():
                    return False
                break
            time.sleep(POLL_SECONDS)
        os.replace(path, shard)
        return True

    def stop(self) -> None:
        """Ends the helpers (an episode half-collected is lost; every written one is whole)."""
        for helper in self.helpers:
            helper.terminate()
        for helper in self.helpers:
            helper.join()
