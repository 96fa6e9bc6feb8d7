"""The protocol's open targets, run by run (``protocol-report --targets``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cfpred.experiments.protocol_targets import SLOT_SCENARIOS, TARGETS, targets_table


def _figures(false_calls: float | None, last_100: float, slot: list[float], hours: float | None) -> dict[str, Any]:
    """The figures a target reads, as an archived run's protocol.json holds them."""
    scenarios = [{"scenario": "nominal", "inserted_rate": 1.0}]
    scenarios += [{"scenario": name, "inserted_rate": rate} for name, rate in zip(SLOT_SCENARIOS, slot)]
    after = None if false_calls is None else {"false_calls_per_20k": false_calls, "inserted_rate": 0.8}
    return {
        "after_switch": after,
        "final_inserted_rate_100": last_100,
        "scenarios": scenarios,
        "robot_hours_to_84": hours,
    }


def _rows(table: str) -> dict[str, list[str]]:
    """The table's rows by their first cell."""
    lines = table.splitlines()[2:]
    cells = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]
    return {row[0]: row[1:] for row in cells}


def test_each_run_is_judged_against_each_target_and_the_runs_that_meet_it_are_counted() -> None:
    runs = [Path("good"), Path("gamed"), Path("slow"), Path("never_switched")]
    figures = [
        _figures(0.0, 0.90, [0.95, 0.85, 0.80], 0.60),  # meets every target, the slot's bound exactly
        _figures(2.5, 0.84, [0.95, 0.65, 0.90], 0.55),  # calls without an insertion, the last 100 short, 1 cm short
        _figures(1.0, 0.88, [0.90, 0.90, 0.90], None),  # never reached 84 %
        _figures(None, 0.86, [0.90, 0.90, 0.90], 0.70),  # no grasp switch: its false calls are unknown
    ]
    rows = _rows(targets_table(runs, figures))
    calls, last_100, slot, hours = (rows[target.label] for target in TARGETS)
    assert calls == ["0.0 (yes)", "2.5 (no)", "1.0 (yes)", "n/a", "2 of 3"]  # an unknown figure counts for neither
    assert last_100 == ["0.90 (yes)", "0.84 (no)", "0.88 (yes)", "0.86 (yes)", "3 of 4"]
    assert slot == ["0.80 (yes)", "0.65 (no)", "0.90 (yes)", "0.90 (yes)", "3 of 4"]  # the least of the three
    assert hours == ["0.600 (yes)", "0.550 (yes)", "not reached (no)", "0.700 (yes)", "3 of 4"]
    assert rows["every target"] == ["yes", "no", "no", "n/a", "1 of 3"]


def test_a_run_without_a_slot_scenario_has_no_slot_figure() -> None:
    figures = _figures(0.0, 0.9, [0.9, 0.9], 0.5)  # slot_moved missing (a run from before the scenario)
    rows = _rows(targets_table([Path("old")], [figures]))
    slot = next(target for target in TARGETS if "slot" in target.label)
    assert rows[slot.label] == ["n/a", "0 of 0"]
    assert rows["every target"] == ["n/a", "0 of 0"]
