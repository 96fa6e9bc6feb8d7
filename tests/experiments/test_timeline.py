"""The protocol's stage times (:mod:`cfpred.experiments.timeline`): summed over calls, a finished stage adds
nothing, an interrupted one keeps its part, a damaged file is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cfpred.experiments.timeline import TIMELINE_FILE, StageTimes


def test_stage_times_add_up_over_calls_and_a_finished_stage_adds_nothing(tmp_path: Path) -> None:
    times = StageTimes(tmp_path)
    times.add("robot_seconds", "collection", 1800.0)
    with pytest.raises(KeyboardInterrupt), times.compute("gvf", done=False):
        raise KeyboardInterrupt  # interrupted: its part is kept
    interrupted = times.seconds["compute_seconds"]["gvf"]
    assert interrupted >= 0

    resumed = StageTimes(tmp_path)  # the next call reads what the first one kept
    resumed.add("robot_seconds", "collection", 900.0)
    with resumed.compute("gvf", done=False):
        pass
    with resumed.compute("classifiers", done=True):  # finished in an earlier call: not timed again
        pass
    assert resumed.hours("robot_seconds") == {"collection": 0.75}
    assert "classifiers" not in resumed.seconds["compute_seconds"]
    assert resumed.seconds["compute_seconds"]["gvf"] >= interrupted
    assert json.loads((tmp_path / TIMELINE_FILE).read_text()) == resumed.seconds


def test_a_damaged_or_edited_timeline_and_a_negative_time_are_refused(tmp_path: Path) -> None:
    (tmp_path / TIMELINE_FILE).write_text("{not json")
    with pytest.raises(ValueError, match="timeline.json is not valid JSON .* remove it to start the timeline again"):
        StageTimes(tmp_path)
    (tmp_path / TIMELINE_FILE).write_text(json.dumps({"robot_seconds": {}}))
    with pytest.raises(ValueError, match=r"holds \['robot_seconds'\], not \['compute_seconds', 'robot_seconds'\]"):
        StageTimes(tmp_path)
    (tmp_path / TIMELINE_FILE).unlink()
    with pytest.raises(ValueError, match="a stage's time must be >= 0 s, got -1.0 for teach"):
        StageTimes(tmp_path).add("robot_seconds", "teach", -1.0)
