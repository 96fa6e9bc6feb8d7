"""The operator's review of the classifier pair's success calls (``--review-success``): an overruled call
ends the episode as a failure, every answer is kept with its image, and the labels train the pair again."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.data import load_dataset
from cfpred.representations.success_classifiers import train_success_classifiers
from cfpred.rl.train import train_policy
from cfpred.robot.labels import LABELS_DIR, LabelError, load_labels, record_label
from tests.robot.classifiers import taught_target_and_pair
from tests.robot.test_robot_training import _config


@pytest.fixture(scope="module")
def eager_pair(tmp_path_factory) -> tuple[Path, Path]:
    """A taught target on the simulated workcell, and a pair of classifiers that call success on every image."""
    return taught_target_and_pair(tmp_path_factory.mktemp("review"), bias=5.0)


def test_the_simulated_reviewer_overrules_every_call_without_an_insertion_and_each_answer_is_kept(
    eager_pair: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    config = _config(
        tiny_gvf_dir,
        *eager_pair,
        steps=30,
        learning_starts=10,
        review_success=True,
        grasp_schedule=None,
        video_every=10,
    )
    summary = train_policy(config, tmp_path / "run", progress=False)
    with open(tmp_path / "run" / "episodes.csv") as file:
        rows = list(csv.DictReader(file))
    # The pair calls success on the first image of every episode; the peg starts 5 to 20 cm from the hole.
    assert len(rows) == 30 and summary["final_success_rate_100"] == 0.0
    assert {(row["ended_by"], row["review"], row["success"]) for row in rows} == {("overruled", "overruled", "False")}
    images, inserted = load_labels([tmp_path / "run"], image_size=84)
    assert images.shape == (30, 84, 84, 3) and not inserted.any()
    videos = sorted(path.name for path in (tmp_path / "run" / "videos").iterdir())
    assert videos == ["episode_000000.gif", "episode_000010.gif", "episode_000020.gif"]
    import imageio.v2 as imageio

    frames = imageio.mimread(tmp_path / "run" / "videos" / "episode_000010.gif")
    assert len(frames) == 2 and frames[0].shape[:2] == (84, 84)  # the reset's frame and the one step's
    without = _config(tiny_gvf_dir, *eager_pair, steps=5, learning_starts=10, grasp_schedule=None)
    train_policy(without, tmp_path / "unreviewed", progress=False)
    with open(tmp_path / "unreviewed" / "episodes.csv") as file:
        assert {row["ended_by"] for row in csv.DictReader(file)} == {"success"}
    assert not (tmp_path / "unreviewed" / LABELS_DIR).exists()
    with pytest.raises(ValueError, match="reviews the robot's success classifiers' calls"):
        type(config)(gvf=str(tiny_gvf_dir), review_success=True)
    with pytest.raises(ValueError, match="renders no images: no video to write"):
        type(config)(state="true_pose", reward="oracle", video_every=5)


def test_the_operators_labels_join_the_pairs_training_and_name_its_models(
    success_dataset: Path,
    tmp_path: Path,
) -> None:
    dataset = load_dataset(success_dataset)
    images, truth = dataset.observations["image"], dataset.infos["is_success"].astype(bool)
    chosen = np.r_[np.flatnonzero(truth)[:3], np.flatnonzero(~truth)[:5]]
    for episode, row in enumerate(chosen):
        record_label(tmp_path / "run", episode, images[row], bool(truth[row]))
    labels = load_labels([tmp_path / "run"], image_size=84)
    assert labels[1].tolist() == [True] * 3 + [False] * 5

    figures = train_success_classifiers(dataset, tmp_path / "pair", steps=5, progress=False, operator_labels=labels)
    assert figures["operator_labels"]["count"] == 8 and figures["operator_labels"]["success"] == 3
    saved = json.loads((tmp_path / "pair" / "first" / "config.json").read_text())
    assert saved["operator_labels"] == figures["operator_labels"]
    plain = train_success_classifiers(dataset, tmp_path / "plain", steps=5, progress=False)
    assert "operator_labels" not in plain
    weights = [(tmp_path / pair / "first" / "model.pt").read_bytes() for pair in ("pair", "plain")]
    assert weights[0] != weights[1]  # the labels changed the minibatches

    weighted = train_success_classifiers(
        dataset, tmp_path / "weighted", steps=5, progress=False, operator_labels=labels, label_fraction=0.25
    )
    assert weighted["label_fraction"] == 0.25 and figures["label_fraction"] == 0.0
    assert (tmp_path / "weighted" / "first" / "model.pt").read_bytes() != weights[0]

    arguments = ["train-success-classifier", "--dataset", str(success_dataset), "--steps", "5"]
    result = CliRunner().invoke(
        cli, [*arguments, "--out", str(tmp_path / "cli"), "--operator-labels", str(tmp_path / "run")]
    )
    assert result.exit_code == 0, result.output
    assert "8 operator labels (3 of them success)" in result.output
    (tmp_path / "empty").mkdir()
    empty = CliRunner().invoke(
        cli, [*arguments, "--out", str(tmp_path / "e"), "--operator-labels", str(tmp_path / "empty")]
    )
    assert empty.exit_code == 2 and "holds no operator labels" in empty.output
    (tmp_path / "run" / LABELS_DIR / "episode_000000.npz").write_bytes(b"not a label")
    with pytest.raises(LabelError, match="is damaged"):
        load_labels([tmp_path / "run"], image_size=84)
    with pytest.raises(LabelError, match=r"the classifiers read uint8 \(42, 42, 3\)"):
        record_label(tmp_path / "other", 0, images[0], True)
        load_labels([tmp_path / "other"], image_size=42)


def test_a_share_of_each_minibatch_from_the_labels_teaches_the_pair_what_they_say(
    success_dataset: Path, tmp_path: Path
) -> None:
    """Success images the operator overrules (as a peg short of the success depth at an unseen grasp looks to
        the pair): drawn at their own weight, among the dataset's thousands of failure images, the pair still calls
        them successes (the same images stand in the dataset as successes); with a quarter of each minibatch from
    the labels their probability falls by more than 0.3 (to 0.01-0.55 here)."""
    from cfpred.representations.success_classifiers import ClassifierPair

    dataset = load_dataset(success_dataset)
    images, truth = dataset.observations["image"], dataset.infos["is_success"].astype(bool)
    overruled = images[np.flatnonzero(truth)[:4]]
    labels = (overruled, np.zeros(len(overruled), dtype=bool))
    called = {}
    for fraction in (0.0, 0.25):
        out = tmp_path / f"pair_{fraction}"
        train_success_classifiers(
            dataset, out, steps=300, progress=False, operator_labels=labels, label_fraction=fraction
        )
        called[fraction] = ClassifierPair(out / "first", out / "second").probabilities(overruled).min(axis=1)
    assert np.all(called[0.0] > 0.9) and np.all(called[0.25] < called[0.0] - 0.3), called
