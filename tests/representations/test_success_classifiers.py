"""``cfpred train-success-classifier``: two classifiers on one dataset, and the pair's held-out error rates."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.data import load_dataset
from cfpred.representations.success_classifiers import (
    ClassifierPair,
    _by_episode,
    error_rates,
    figures_table,
    train_success_classifiers,
)
from tests.manifests import reseal
from tests.robot.classifiers import constant_classifier


def test_error_rates_count_each_kind_of_mistake() -> None:
    truth = np.array([True, True, False, False, False])
    said = np.array([True, False, True, False, False])
    assert error_rates(said, truth) == {"accuracy": 0.6, "false_positive_rate": 1 / 3, "false_negative_rate": 0.5}


def test_the_episode_figures_say_where_the_first_call_would_end_each_episode() -> None:
    # Four episodes: called at its success, 3 steps early, missed, and a failure called once.
    truth = np.array([0, 0, 1, 0, 0, 0, 1, 0, 1, 0, 0, 0], bool)
    said = np.array([0, 0, 1, 1, 0, 1, 1, 0, 0, 0, 1, 0], bool)
    episodes = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 3, 3, 3])
    figures = _by_episode(said, truth, episodes)
    assert figures == {
        "success_episodes": 3,
        "called_at_success": 1,
        "called_early": 1,
        "median_steps_early": 3.0,
        "missed": 1,
        "failure_episodes": 1,
        "called_on_failure": 1,
    }


def test_the_pair_is_at_most_as_often_falsely_positive_as_either(success_dataset: Path, tmp_path: Path) -> None:
    figures = train_success_classifiers(load_dataset(success_dataset), tmp_path / "pair", steps=20, progress=False)
    for name in ("first", "second"):
        assert figures["pair"]["false_positive_rate"] <= figures[name]["false_positive_rate"]
        assert figures["pair"]["false_negative_rate"] >= figures[name]["false_negative_rate"]
    assert figures["held_out_success_images"] > 0
    assert json.loads((tmp_path / "pair" / "pair.json").read_text()) == figures
    ClassifierPair(tmp_path / "pair" / "first", tmp_path / "pair" / "second")  # two different models
    assert sum(row["failure_images"] for row in figures["pair_false_positives_by_depth"]) == (
        figures["held_out_images"] - figures["held_out_success_images"]
    )
    episodes = figures["pair_by_episode"]
    assert episodes["called_at_success"] + episodes["called_early"] + episodes["missed"] == episodes["success_episodes"]
    assert "the pair's first call of success" in figures_table(figures)
    sweep = figures["pair_by_threshold"]
    assert {key: value for key, value in sweep[0].items() if key != "threshold"} == figures["pair"]
    assert all(a["false_positive_rate"] >= b["false_positive_rate"] for a, b in itertools.pairwise(sweep))
    assert all(a["false_negative_rate"] <= b["false_negative_rate"] for a, b in itertools.pairwise(sweep))
    assert "pair's decision threshold" in figures_table(figures)
    with pytest.raises(ValueError, match="different seeds"):
        train_success_classifiers(load_dataset(success_dataset), tmp_path / "same", steps=5, seeds=(3, 3))


def test_a_rerun_measures_again_without_training_again(success_dataset: Path, tmp_path: Path, monkeypatch) -> None:
    from cfpred.representations import success_classifiers as classifiers

    dataset = load_dataset(success_dataset)
    first = train_success_classifiers(dataset, tmp_path / "pair", steps=5, progress=False)

    def refuse(*_, **__):
        raise AssertionError("a finished classifier was trained again")

    monkeypatch.setattr(classifiers, "train_representation", refuse)
    assert train_success_classifiers(dataset, tmp_path / "pair", steps=5, progress=False) == first
    for name in ("first", "second"):  # as written before the minibatch's share of success images was a setting
        saved = json.loads((tmp_path / "pair" / name / "config.json").read_text())
        del saved["training"]["positive_fraction"]
        (tmp_path / "pair" / name / "config.json").write_text(json.dumps(saved))
        reseal(tmp_path / "pair" / name)
    assert train_success_classifiers(dataset, tmp_path / "pair", steps=5, progress=False) == first


def test_the_command_prints_the_table(success_dataset: Path, tmp_path: Path) -> None:
    arguments = ["train-success-classifier", "--dataset", str(success_dataset), "--out", str(tmp_path / "p")]
    result = CliRunner().invoke(cli, [*arguments, "--steps", "5"])
    assert result.exit_code == 0, result.output
    assert "| pair" in result.output and "false-positive rate" in result.output and "1 to 2 cm" in result.output
    bad = CliRunner().invoke(cli, [*arguments, "--seeds", "0"])
    assert bad.exit_code == 2 and "two integers" in bad.output
    share = CliRunner().invoke(cli, [*arguments, "--positive-fraction", "1"])
    assert share.exit_code == 2 and "--positive-fraction" in share.output


def test_the_pairs_confidence_is_its_less_sure_classifier(tmp_path: Path) -> None:
    """Classifiers that always answer with logits 5 and 2 (both say success), then 5 and -1 (one does not):
    the pair's confidence is the smaller probability, and its call is both saying success."""
    image = np.zeros((84, 84, 3), dtype=np.uint8)
    sure = constant_classifier(tmp_path / "sure", bias=5.0, seed=0)
    for bias, says in ((2.0, True), (-1.0, False)):
        pair = ClassifierPair(sure, constant_classifier(tmp_path / f"other_{bias}", bias=bias, seed=1))
        called, confidence = pair.judge(image)
        assert (called, pair(image)) == (says, says) and confidence == pytest.approx(1 / (1 + np.exp(-bias)))
