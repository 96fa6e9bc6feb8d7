"""The operator's review of the classifier pair's success calls (``--review-success``): an overruled call
ends the episode as a failure, every answer is kept with its image, and the labels train the pair again; and
the success key (``--success-key``) for a success the pair missed."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.controllers.factory import make_controller
from cfpred.data import load_dataset
from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
from cfpred.episodes import run_episode
from cfpred.representations.success_classifiers import ClassifierPair, train_success_classifiers
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.train import train_policy
from cfpred.robot.labels import LABELS_DIR, LabelError, load_labels, record_label
from cfpred.robot.success_key import SuccessKey, success_key_pressed
from cfpred.robot.target import TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell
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
    eager = float(1 / (1 + np.exp(np.float32(-5.0))))  # both classifiers' probability on every image
    assert all(float(row["call_confidence"]) == pytest.approx(eager) for row in rows)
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
        unreviewed = list(csv.DictReader(file))
    assert {row["ended_by"] for row in unreviewed} == {"success"}
    assert all(float(row["call_confidence"]) == pytest.approx(eager) for row in unreviewed)
    assert not (tmp_path / "unreviewed" / LABELS_DIR).exists()
    # Reviewing only the calls the pair is less sure of than 0.99 asks none of these (0.9933 each) ...
    sure = _config(tiny_gvf_dir, *eager_pair, steps=5, learning_starts=10, grasp_schedule=None, review_success=True)
    train_policy(dataclasses.replace(sure, review_below=0.99), tmp_path / "sure", progress=False)
    with open(tmp_path / "sure" / "episodes.csv") as file:
        assert {(row["ended_by"], row["review"]) for row in csv.DictReader(file)} == {("success", "")}
    assert not (tmp_path / "sure" / LABELS_DIR).exists()
    # ... and below 0.999 every one of them, which the simulator's ground truth overrules.
    train_policy(dataclasses.replace(sure, review_below=0.999), tmp_path / "doubtful", progress=False)
    with open(tmp_path / "doubtful" / "episodes.csv") as file:
        assert {(row["ended_by"], row["review"]) for row in csv.DictReader(file)} == {("overruled", "overruled")}
    with pytest.raises(ValueError, match=r"it needs review_success and a confidence in \(0.5, 1\]"):
        dataclasses.replace(sure, review_success=False, review_below=0.99)
    with pytest.raises(ValueError, match=r"a confidence in \(0.5, 1\] .* got 0.4"):
        dataclasses.replace(sure, review_below=0.4)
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


@pytest.fixture(scope="module")
def blind_pair(tmp_path_factory) -> tuple[Path, Path]:
    """A taught target on the simulated workcell, and a pair of classifiers that never call success."""
    return taught_target_and_pair(tmp_path_factory.mktemp("blind"), bias=-5.0)


def test_the_success_key_is_ctrl_backslash_taken_once_per_press_and_only_inside() -> None:
    before = signal.getsignal(signal.SIGQUIT)
    with SuccessKey():
        assert not success_key_pressed()
        os.kill(os.getpid(), signal.SIGQUIT)
        assert success_key_pressed()
        assert not success_key_pressed()  # taken
    assert signal.getsignal(signal.SIGQUIT) == before and not success_key_pressed()


def test_a_success_the_pair_misses_ends_the_episode_when_the_operator_calls_it(blind_pair: tuple[Path, Path]) -> None:
    # PBVS inserts the peg on the workcell; the blind pair never says so, the simulated operator does.
    target, classifiers = blind_pair
    workcell = SimulatedWorkcell(seed=0)
    pair = ClassifierPair(classifiers / "first", classifiers / "second")
    env = PegInHoleRealEnv(
        workcell.driver, workcell.camera, TaughtTarget.load(target), pair, missed_success=workcell.missed_success
    )
    controller = make_controller("pbvs", seed=0)
    endings = []
    for seed in range(3):
        controller.reset(seed=seed)
        episode = run_episode(env, lambda o, i: controller.act(o, i)[0], seed, max_steps=100)
        endings.append((episode.ending, episode.review, episode.success, workcell.is_success()))
    workcell.close()
    assert ("success", "missed", True, True) in endings
    assert all(review != "missed" or inserted for _, review, _, inserted in endings)


def test_a_run_with_the_success_key_logs_the_missed_successes_and_keeps_them_as_labels(
    blind_pair: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    calls = []

    def every_twentieth_step(self) -> bool:  # an operator who calls a success on every 20th step asked
        calls.append(None)
        return len(calls) % 20 == 0

    monkeypatch.setattr(SimulatedWorkcell, "missed_success", every_twentieth_step)
    config = _config(tiny_gvf_dir, *blind_pair, steps=60, learning_starts=10, success_key=True, grasp_schedule=None)
    train_policy(config, tmp_path / "run", progress=False)
    with open(tmp_path / "run" / "episodes.csv") as file:
        rows = list(csv.DictReader(file))
    missed = [row for row in rows if row["review"] == "missed"]
    assert len(missed) == 3 and all(row["success"] == "True" and row["ended_by"] == "success" for row in missed)
    assert all(row["review"] == "" for row in rows if row not in missed)
    images, inserted = load_labels([tmp_path / "run"], image_size=84)
    assert images.shape == (3, 84, 84, 3) and inserted.all()
    with pytest.raises(ValueError, match="success_key calls a success the robot's classifier pair missed"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), success_key=True)
