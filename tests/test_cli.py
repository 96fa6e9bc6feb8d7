"""The ``cfpred`` command line."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
from click.testing import CliRunner

from cfpred.cli import cli


def test_rollout_json_last_line_has_the_results(tmp_path: Path) -> None:
    video = tmp_path / "pbvs.gif"
    result = CliRunner().invoke(
        cli, ["rollout", "--controller", "pbvs", "--episodes", "2", "--seed", "0", "--video", str(video), "--json"]
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["episodes"] == 2
    assert 0.0 <= summary["success_rate"] <= 1.0
    assert 1 <= summary["mean_steps"] <= 100
    frames = imageio.mimread(video)
    assert len(frames) > 2 and frames[0].shape[1] > frames[0].shape[0]  # two views side by side


def test_rollout_random_controller() -> None:
    result = CliRunner().invoke(cli, ["rollout", "--controller", "random", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output.strip().splitlines()[-1])["success_rate"] == 0.0


def test_unknown_controller_is_refused_with_the_choices() -> None:
    result = CliRunner().invoke(cli, ["rollout", "--controller", "teleop"])
    assert result.exit_code == 2
    assert "pbvs" in result.output and "random" in result.output


def test_bad_video_suffix_is_refused(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["rollout", "--episodes", "1", "--video", str(tmp_path / "x.avi")])
    assert result.exit_code == 2
    assert ".gif" in result.output
    assert not (tmp_path / "x.avi").exists()
