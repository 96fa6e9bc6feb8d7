"""The run directory's logs: one writer, one typed reader, and a clear error for a log no run writes."""

from __future__ import annotations

from pathlib import Path

import pytest

from cfpred.rl.run_dir import EpisodeRow, EvalRow, RunFileError, read_episodes, read_evaluations, write_logs


def _episode(step: int, **extra: object) -> dict[str, object]:
    return {"step": step, "episode": step // 100, "success": step > 100, "return": -1.5, "length": 100,
            "success_rate_100": 0.5, **extra}  # fmt: skip


def test_what_the_writer_writes_the_reader_reads_typed(tmp_path: Path) -> None:
    write_logs(
        tmp_path,
        [_episode(100, ended_by="time limit", inserted=False), _episode(200, ended_by="success", inserted=True)],
        [{"step": 200, "success_rate": 1.0, "mean_return": 3.25}],
    )
    first, second = read_episodes(tmp_path)
    assert first == EpisodeRow(100, 1, False, -1.5, 100, 0.5, ended_by="time limit", inserted=False)
    assert second.success is True and second.inserted is True and second.review is None  # not logged: None
    assert read_evaluations(tmp_path) == [EvalRow(200, 1.0, 3.25)]


def test_a_run_that_has_just_started_has_no_rows(tmp_path: Path) -> None:
    assert read_episodes(tmp_path) == [] and read_evaluations(tmp_path) == []


def test_an_empty_optional_value_is_none(tmp_path: Path) -> None:
    write_logs(tmp_path, [_episode(100, review="", loop_hz=None)], [])
    (row,) = read_episodes(tmp_path)
    assert row.review is None and row.loop_hz is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("step,episode,success,return,length,success_rate_100,colour\n1,1,True,0,1,0,red\n", "unknown columns"),
        ("step,episode,success,return,length\n1,1,True,0,1\n", "missing columns \\['success_rate_100'\\]"),
        ("step,episode,success,return,length,success_rate_100\n1,1,yes,0,1,0\n", "line 2, column 'success'"),
        ("step,episode,success,return,length,success_rate_100\n1.5,1,True,0,1,0\n", "line 2, column 'step'"),
    ],
)
def test_a_log_no_run_writes_is_refused_with_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "episodes.csv").write_text(text)
    with pytest.raises(RunFileError, match=message):
        read_episodes(tmp_path)


def test_the_writer_refuses_a_column_the_reader_does_not_know(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="colour"):
        write_logs(tmp_path, [_episode(100, colour="red")], [])
    assert not (tmp_path / "episodes.csv").exists()


def test_where_a_run_computes_and_is_watched_is_not_part_of_its_identity() -> None:
    from cfpred.rl.run_dir import comparable_config

    base = {"config": {"steps": 100, "learner_address": None, "live_view": None}}
    watched = {"config": {"steps": 100, "learner_address": "local", "live_view": 8080}}
    longer = {"config": {"steps": 200, "learner_address": None, "live_view": None}}
    assert comparable_config(base) == comparable_config(watched) != comparable_config(longer)
