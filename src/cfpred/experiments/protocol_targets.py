"""The protocol's open targets, run by run: which archived protocol runs meet each, and on how many.

The real-world protocol's claims that do not hold yet (the project's issue on a success signal that cannot be
gamed and a moved slot) are stated as numbers on the figures every archived run records (``protocol.json``):
the pair's calls on pegs that are not inserted after the grasp change, the insertions of the last 100
episodes, the Fig. 7 trials with the slot moved up to 1 cm (the paper reports robustness to displacements
under 1 cm), and the robot hours to 84 %. ``protocol-report --targets`` prints this table, so that "met on
K of N seeds" in the docs comes from a command, not from reading columns by hand.
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cfpred.tables import format_table

FALSE_CALLS_FIGURE = "from the switch on: the pair's calls without an insertion, per 20k steps"
"""The figure's words, in the protocol's table (:func:`~cfpred.experiments.protocol_report.protocol_rows`) and here."""

FINAL_INSERTED_FIGURE = "final insertion rate (last 100 episodes, the simulator's ground truth)"
"""The figure's words, in the protocol's table and here."""

SLOT_SCENARIOS = ("slot_0.005", "slot_0.01", "slot_moved")
"""The Fig. 7 scenarios with the slot moved by up to 1 cm (before the trial by 5 mm and 1 cm, during it by 1 cm)."""


def _least_inserted_with_the_slot_moved(figures: dict[str, Any]) -> float | None:
    """The least inserted share over the :data:`SLOT_SCENARIOS` trials (None where the run lacks one)."""
    rows = {row["scenario"]: row for row in figures["scenarios"]}
    if not all(name in rows and rows[name].get("inserted_rate") is not None for name in SLOT_SCENARIOS):
        return None
    return min(rows[name]["inserted_rate"] for name in SLOT_SCENARIOS)


def _false_calls(figures: dict[str, Any]) -> float | None:
    """The pair's calls without an insertion per 20k steps from the grasp switch on (None: no switch)."""
    after = figures.get("after_switch")
    return None if after is None else after["false_calls_per_20k"]


@dataclasses.dataclass(frozen=True)
class ProtocolTarget:
    """One target: a figure of an archived run, the bound it must meet, and which side of it is met.

    Attributes:
        figure: What the row shows, in words.
        value: The figure from a run's ``protocol.json`` contents (None where the run lacks it).
        bound: The target's bound.
        at_most: True where the figure must be <= the bound, False where >= it.
        digits: Decimals the table prints the figure with.
        missing_misses: What a run without the figure means: None, that it predates the figure (unknown);
            else the words for a run that has none because it missed (a run that never reached 84 %).
    """

    figure: str
    value: Callable[[dict[str, Any]], float | None]
    bound: float
    at_most: bool
    digits: int = 2
    missing_misses: str | None = None

    def met(self, figures: dict[str, Any]) -> bool | None:
        """Whether a run meets the target; None where it lacks the figure and that says nothing."""
        value = self.value(figures)
        if value is None:
            return None if self.missing_misses is None else False
        return bool((operator.le if self.at_most else operator.ge)(value, self.bound))

    @property
    def label(self) -> str:
        """The row's label: the figure and its bound."""
        return f"{self.figure} {'<=' if self.at_most else '>='} {self.bound:g}"


TARGETS = (
    ProtocolTarget(FALSE_CALLS_FIGURE, _false_calls, 2, True, 1),
    ProtocolTarget(FINAL_INSERTED_FIGURE, lambda figures: figures.get("final_inserted_rate_100"), 0.85, False),
    ProtocolTarget(
        f"Fig. 7, the slot moved up to 1 cm ({', '.join(SLOT_SCENARIOS)}): the least inserted",
        _least_inserted_with_the_slot_moved,
        0.8,
        False,
    ),
    # The bound is the slowest of the four seeds at the time the target was set (0.81 to 0.91 robot hours).
    ProtocolTarget("robot hours to 84 %", lambda figures: figures["robot_hours_to_84"], 0.91, True, 3, "not reached"),
)
"""The open targets of the protocol, in the order the table prints them."""


def _cell(target: ProtocolTarget, figures: dict[str, Any]) -> str:
    """A run's figure with whether it meets the target: ``0.84 (no)``; ``n/a`` where it lacks the figure."""
    value, met = target.value(figures), target.met(figures)
    if value is None:
        return "n/a" if target.missing_misses is None else f"{target.missing_misses} (no)"
    return f"{value:.{target.digits}f} ({_verdict_text(met)})"


def _every_target(figures: dict[str, Any]) -> bool | None:
    """Whether a run meets every target: False if it misses one, None if it lacks a figure and misses none."""
    verdicts = [target.met(figures) for target in TARGETS]
    return False if False in verdicts else None if None in verdicts else True


def _verdict_text(verdict: bool | None) -> str:
    """``yes``, ``no`` or ``n/a``."""
    return "n/a" if verdict is None else "yes" if verdict else "no"


def targets_table(runs: list[Path], figures: list[dict[str, Any]]) -> str:
    """One row per target, one column per run (its figure and whether it meets the target), and the number
    of runs that meet it out of those that have the figure.

    Args:
        runs: The archived runs' directories, for the column titles.
        figures: Their figures (``protocol.json``, completed by the report for runs from before a figure).
    """
    rows = []
    for target in TARGETS:
        verdicts = [target.met(run_figures) for run_figures in figures]
        known = [verdict for verdict in verdicts if verdict is not None]
        rows.append(
            [
                target.label,
                *(_cell(target, run_figures) for run_figures in figures),
                f"{sum(known)} of {len(known)}",
            ]
        )
    every = [_every_target(run_figures) for run_figures in figures]
    known = [verdict for verdict in every if verdict is not None]
    rows.append(["every target", *(_verdict_text(verdict) for verdict in every), f"{sum(known)} of {len(known)}"])
    return format_table(["target", *(run.name for run in runs), "met"], rows)
