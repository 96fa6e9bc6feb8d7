"""Insertions per window of online steps, as counted from a run's episodes.csv."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from cfpred.experiments.learning import insertions_per_window, window_report
from cfpred.rl.run_dir import read_episodes


def _write_run(run_dir: Path, ends_and_successes: list[tuple[int, bool]]) -> Path:
    run_dir.mkdir()
    with open(run_dir / "episodes.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, ["step", "episode", "success", "return", "length", "success_rate_100"])
        writer.writeheader()
        for index, (step, success) in enumerate(ends_and_successes, start=1):
            writer.writerow(
                {
                    "step": step,
                    "episode": index,
                    "success": success,
                    "return": 0.0,
                    "length": 50,
                    "success_rate_100": 0.5,
                }
            )
    return run_dir


def test_an_episode_counts_in_the_window_of_its_last_step(tmp_path: Path) -> None:
    run = _write_run(tmp_path / "run", [(10, False), (100, True), (250, True), (300, True), (301, False)])
    episodes = read_episodes(run)
    assert insertions_per_window(episodes, window=100) == [1, 0, 2, 0]  # step 300 ends window 3; 301 opens 4
    assert insertions_per_window(episodes, window=1000) == [3]
    assert insertions_per_window([], window=100) == []
    table = window_report([run], window=100)
    row = table.splitlines()[2].split("|")
    assert [cell.strip() for cell in row[1:-1]] == [str(run), "1, 0, 2, 0", "3", "5", "0.5"]
    assert "insertions per 100 steps" in table.splitlines()[0]


def test_bad_input_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="episodes.csv"):
        window_report([tmp_path])
    with pytest.raises(ValueError, match="window"):
        insertions_per_window([], window=0)
