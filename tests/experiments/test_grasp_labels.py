"""Labelling rounds at drawn grasps (:mod:`cfpred.experiments.grasp_labels`): each call of the pair is put to
the operator and kept with its image; a finished round is not played again; the grasp is the taught one
after."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cfpred.experiments.grasp_labels import ROUND_FILE, label_round
from cfpred.representations.success_classifiers import ClassifierPair
from cfpred.robot.labels import load_labels
from cfpred.robot.target import TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell
from tests.robot.classifiers import taught_target_and_pair


def _round(root: Path, bias: float, out: Path, episodes: int = 3):
    root.mkdir()
    target, classifiers = taught_target_and_pair(root, bias=bias)
    workcell = SimulatedWorkcell(seed=0)
    try:
        pair = ClassifierPair(classifiers / "first", classifiers / "second")
        figures = label_round(workcell, TaughtTarget.load(target), pair, out, 0, episodes, seed=0, success_frames=2)
        assert (workcell.layout.grasp_offset, workcell.layout.grasp_tilt) == (0.0, 0.0)  # the taught grasp after
        return figures
    finally:
        workcell.close()


def test_a_pair_that_calls_every_image_is_overruled_on_every_episode_and_each_answer_kept(tmp_path: Path) -> None:
    out = tmp_path / "round_0"
    figures = _round(tmp_path / "always", 5.0, out)
    assert (figures.episodes, figures.calls, figures.overruled, figures.confirmed) == (3, 3, 3, 0)
    assert figures.missed == 0 and figures.robot_seconds > 0
    images, answers = load_labels([out], 84)
    assert images.shape == (3, 84, 84, 3) and not answers.any()  # the peg in the air, called after 2 frames
    labels = {path: path.read_bytes() for path in out.rglob("*.npz")}
    assert json.loads((out / ROUND_FILE).read_text())["calls"] == 3
    assert _round(tmp_path / "again", 5.0, out) == figures  # finished: returned, not played again
    assert {path: path.read_bytes() for path in out.rglob("*.npz")} == labels
    with pytest.raises(ValueError, match="holds a round played with .* not .*'episodes': 4"):
        _round(tmp_path / "more", 5.0, out, episodes=4)  # another round's settings: refused, not returned


def test_a_pair_that_never_calls_asks_nothing_and_each_episode_ends_at_the_time_limit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With no call and a torque stop too high to end it, an episode ends at a training episode's time limit
    (played one step past it here, so that an episode without a limit fails instead of running on)."""
    from cfpred.episodes import run_episode
    from cfpred.experiments import grasp_labels
    from cfpred.robot.safety import SafetyLimits
    from cfpred.task import MAX_EPISODE_STEPS

    lengths: list[int] = []

    def bounded(*args, **kwargs):
        episode = run_episode(*args, **kwargs, max_steps=MAX_EPISODE_STEPS + 1)
        lengths.append(episode.steps)
        return episode

    monkeypatch.setattr(grasp_labels, "run_episode", bounded)
    (tmp_path / "never").mkdir()
    target, classifiers = taught_target_and_pair(tmp_path / "never", bias=-5.0)
    workcell = SimulatedWorkcell(seed=0)
    try:
        pair = ClassifierPair(classifiers / "first", classifiers / "second")
        unstopped = SafetyLimits.with_torque_thresholds((1e4,) * 7)
        figures = label_round(workcell, TaughtTarget.load(target), pair, tmp_path / "round_0", 0, 2, 0, unstopped)
    finally:
        workcell.close()
    assert (figures.calls, figures.overruled) == (0, 0) and figures.missed is not None
    assert lengths == [MAX_EPISODE_STEPS] * 2
    assert not (tmp_path / "round_0" / "operator_labels").exists()


def test_a_round_needs_an_episode(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one episode"):
        _round(tmp_path / "none", 5.0, tmp_path / "round_0", episodes=0)


def test_the_robot_command_plays_a_round_and_says_how_to_use_its_labels(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from cfpred.cli import cli

    target, classifiers = taught_target_and_pair(tmp_path, bias=5.0)
    arguments = ["robot", "label-grasps", "--target", str(target), "--classifiers", str(classifiers)]
    result = CliRunner().invoke(cli, [*arguments, "--out", str(tmp_path / "round_0"), "--episodes", "2"])
    assert result.exit_code == 0, result.output
    assert "round 0: 2 episodes, the pair called 2 (2 overruled, 0 insertions it missed)" in result.output
    assert f"--operator-labels {tmp_path / 'round_0'}" in result.output
    refused = CliRunner().invoke(cli, [*arguments[:-1], str(tmp_path), "--out", str(tmp_path / "round_1")])
    assert (
        refused.exit_code != 0
        and "Traceback" not in refused.output
        and "not a finished representation model" in refused.output
    )
