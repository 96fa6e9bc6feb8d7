"""The real robot's terminal reward: two success classifiers that must agree, and their training
(``cfpred train-success-classifier``).

Two ``classifier`` representations (:mod:`cfpred.representations`) are trained on one dataset with
different seeds (initial weights and minibatches), so that their errors are not the same errors; the pair
says success only when both do (:class:`ClassifierPair`, a
:class:`~cfpred.robot.success.SuccessDetector`). Both hold out the same
episodes (the dataset's last ``holdout_fraction``), on which this module measures each classifier's and the
pair's accuracy, false-positive rate (failure images called success: the error that rewards a policy for
nothing) and false-negative rate, and, per held-out episode, what the pair's first call of success would do
as a terminal reward: end a successful episode at its success, before it, or never, and end a failed one;
and the pair's error rates at higher decision thresholds (:data:`THRESHOLD_SWEEP`), to show what a stricter
pair would trade (measured on the held-out images, so a threshold is not to be chosen from them).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cfpred.data import OfflineDataset
from cfpred.files import write_json
from cfpred.gvf.learner import dataset_fingerprint
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.representations.model import RepresentationError, load
from cfpred.representations.train import held_out_rows, labels_digest, train_representation
from cfpred.robot.driver import RobotReading
from cfpred.tables import format_table, rate_text

DECISION_THRESHOLD = 0.5
"""Probability of success above which a classifier says success."""


class ClassifierPair:
    """Success when both of two classifiers give a probability above :data:`DECISION_THRESHOLD`.

    Args:
        first: A ``classifier`` representation model directory.
        second: Another, trained independently (another seed).

    Raises:
        RepresentationError: a directory is not a classifier, the two are the same model, or their image
            sizes differ.
    """

    def __init__(self, first: Path | str, second: Path | str) -> None:
        (self._first, first_config), (self._second, second_config) = (
            load(first, kind="classifier"),
            load(second, kind="classifier"),
        )
        self.identity = f"{first_config['weights_sha256']},{second_config['weights_sha256']}"
        """The two classifiers' weight digests: which pair this is."""
        if first_config["weights_sha256"] == second_config["weights_sha256"]:
            raise RepresentationError(f"{first} and {second} are one classifier: train the second with another seed")
        sizes = {self._first.config.image_size, self._second.config.image_size}
        if len(sizes) != 1:
            raise RepresentationError(f"the two classifiers read different image sizes: {sorted(sizes)}")
        self.image_size = sizes.pop()

    def probabilities(self, images: np.ndarray) -> np.ndarray:
        """Each classifier's probability of success, (N, 2), for images (N, H, W, 3) uint8."""
        batch = torch.from_numpy(np.ascontiguousarray(images))
        with torch.no_grad():
            logits = torch.cat([self._first(batch), self._second(batch)], dim=1)
        return torch.sigmoid(logits).numpy()

    def judge(self, image: np.ndarray, reading: RobotReading | None = None) -> tuple[bool, float]:
        """Whether both classifiers see success in ``image``, and the pair's confidence in it: the smaller of
        the two probabilities, above :data:`DECISION_THRESHOLD` exactly when both are (``reading`` is not
        read; a :class:`~cfpred.robot.success.ScoredDetector`).

        Raises:
            ValueError: ``image`` is not of the classifiers' size.
        """
        if image.shape != (self.image_size, self.image_size, 3):
            raise ValueError(
                f"the classifiers read {self.image_size}x{self.image_size} RGB images, got shape {image.shape}"
            )
        confidence = float(np.min(self.probabilities(image[None])[0]))
        return confidence > DECISION_THRESHOLD, confidence

    def __call__(self, image: np.ndarray, reading: RobotReading | None = None) -> bool:
        """Whether both classifiers see success in ``image`` (:meth:`judge`'s call)."""
        return self.judge(image, reading)[0]


DEPTH_BINS = (-np.inf, -0.05, 0.0, 0.01, 0.02, np.inf)
"""m: the insertion depths (of the peg tip below the hole entrance) by which false positives are counted."""
CLASSIFIER_DIRS = ("first", "second")
"""The two classifiers' directories under the output directory."""
FIGURES_FILE = "pair.json"
THRESHOLD_SWEEP = (DECISION_THRESHOLD, 0.9, 0.97, 0.99)
"""The decision thresholds at which the pair's held-out error rates are also measured; the first is the one
the pair uses."""


def error_rates(says_success: np.ndarray, is_success: np.ndarray) -> dict[str, float | None]:
    """Accuracy, false-positive rate (of failure images) and false-negative rate (of success images); a rate
    without images to count it on is None."""
    return {
        "accuracy": float(np.mean(says_success == is_success)),
        "false_positive_rate": float(np.mean(says_success[~is_success])) if (~is_success).any() else None,
        "false_negative_rate": float(np.mean(~says_success[is_success])) if is_success.any() else None,
    }


def _finished(
    directory: Path,
    config: RepresentationTrainConfig,
    dataset: OfflineDataset,
    operator_labels: tuple[np.ndarray, np.ndarray] | None,
) -> bool:
    """Whether ``directory`` holds a classifier trained to ``config`` on ``dataset`` and ``operator_labels``
    (a rerun does not redo it).

    A saved config that lacks a setting added since it was written had that setting's default."""
    try:
        _, saved = load(directory, kind="classifier")
        trained_with = RepresentationTrainConfig(**saved.get("training", {}))
    except (RepresentationError, TypeError, ValueError):  # no model, or a config this code cannot read
        return False
    labels = None if operator_labels is None else labels_digest(operator_labels)
    return (
        trained_with == config
        and saved.get("dataset_fingerprint") == dataset_fingerprint(dataset)
        and saved.get("operator_labels") == labels
    )


def _insertion_depths(dataset: OfflineDataset, rows: np.ndarray) -> np.ndarray:
    """The peg tip's insertion depth (m) at each of ``rows``, replayed from the dataset's simulator states."""
    from cfpred.envs.peg_in_hole import PegInHoleEnv

    states = dataset.sim_states("counting false positives by insertion depth")[rows]
    simulator = PegInHoleEnv(**{**dataset.env_kwargs, "observe_image": False})
    depths = np.array([simulator.set_state(state)[1]["insertion_depth"] for state in states])
    simulator.close()
    return depths


def _by_depth(says_success: np.ndarray, is_success: np.ndarray, depths: np.ndarray) -> list[dict[str, Any]]:
    """The false positives among failure images in each :data:`DEPTH_BINS` interval."""
    rows = []
    for low, high in itertools.pairwise(DEPTH_BINS):
        failures = ~is_success & (depths >= low) & (depths < high)
        rows.append(
            {
                "depth_from_m": None if np.isinf(low) else low,
                "depth_to_m": None if np.isinf(high) else high,
                "failure_images": int(failures.sum()),
                "false_positives": int((says_success & failures).sum()),
            }
        )
    return rows


def _by_episode(says_success: np.ndarray, is_success: np.ndarray, episodes: np.ndarray) -> dict[str, Any]:
    """Where the pair first says success in each episode (``episodes``: each image's episode, in step order),
    as a terminal reward would end it: at a successful episode's success (its first success image), before
    it (how many steps before, the median), or never; and in how many failed episodes at all."""
    early: list[int] = []
    kinds = ("success_episodes", "called_at_success", "missed", "failure_episodes", "called_on_failure")
    counts = dict.fromkeys(kinds, 0)
    for episode in np.unique(episodes):
        says, truth = says_success[episodes == episode], is_success[episodes == episode]
        called = int(np.argmax(says)) if says.any() else None
        if not truth.any():
            counts["failure_episodes"] += 1
            counts["called_on_failure"] += called is not None
            continue
        counts["success_episodes"] += 1
        success = int(np.argmax(truth))
        if called is None or called > success:
            counts["missed"] += 1
        elif called == success:
            counts["called_at_success"] += 1
        else:
            early.append(success - called)
    return {**counts, "called_early": len(early), "median_steps_early": float(np.median(early)) if early else None}


def train_success_classifiers(
    dataset: OfflineDataset,
    out: Path,
    steps: int,
    seeds: tuple[int, int] = (0, 1),
    dataset_path: str = "",
    progress: bool = True,
    positive_fraction: float = RepresentationTrainConfig.positive_fraction,
    operator_labels: tuple[np.ndarray, np.ndarray] | None = None,
    label_fraction: float = RepresentationTrainConfig.label_fraction,
    device: str = RepresentationTrainConfig.device,
) -> dict[str, Any]:
    """Trains (or resumes) both classifiers into ``out/first`` and ``out/second``, measures them and the
    pair on the held-out images, and writes the figures to ``out/pair.json``. ``positive_fraction`` is each
    minibatch's share of success images (:class:`~cfpred.representations.config.RepresentationTrainConfig`);
    ``operator_labels`` (images, answers: :func:`cfpred.robot.labels.load_labels`) join both classifiers'
    training images (the held-out figures stay the dataset's), ``label_fraction`` of each minibatch drawn
    from them; ``device`` is where they train.

    Raises:
        ValueError: equal seeds, or what :func:`~cfpred.representations.train.train_representation` refuses.
    """
    if seeds[0] == seeds[1]:
        raise ValueError(f"the two classifiers need different seeds, got {seeds[0]} twice")
    out = Path(out)
    configs = [
        RepresentationTrainConfig(
            kind="classifier",
            steps=steps,
            seed=seed,
            positive_fraction=positive_fraction,
            label_fraction=label_fraction,
            device=device,
        )
        for seed in seeds
    ]
    for name, config in zip(CLASSIFIER_DIRS, configs):
        if not _finished(out / name, config, dataset, operator_labels):
            train_representation(dataset, out / name, config, dataset_path, progress, operator_labels)
    pair = ClassifierPair(out / CLASSIFIER_DIRS[0], out / CLASSIFIER_DIRS[1])
    rows = held_out_rows(dataset, configs[0].holdout_fraction)
    images, truth = dataset.observations["image"], dataset.infos["is_success"].astype(bool)
    probabilities = np.concatenate([pair.probabilities(images[rows[i : i + 512]]) for i in range(0, len(rows), 512)])
    says = probabilities > DECISION_THRESHOLD
    labels = truth[rows]
    pair_says = np.all(says, axis=1)
    image_episodes = np.repeat(np.arange(dataset.num_episodes), np.bincount(dataset.episode_index) + 1)
    by_threshold = [
        {"threshold": threshold, **error_rates(np.all(probabilities > threshold, axis=1), labels)}
        for threshold in THRESHOLD_SWEEP
    ]
    figures = {
        "held_out_images": len(rows),
        "held_out_success_images": int(labels.sum()),
        "first": error_rates(says[:, 0], labels),
        "second": error_rates(says[:, 1], labels),
        "pair": error_rates(pair_says, labels),
        "pair_by_episode": _by_episode(pair_says, labels, image_episodes[rows]),
        "pair_by_threshold": by_threshold,
        "seeds": list(seeds),
        "steps": steps,
        "positive_fraction": positive_fraction,
        **(
            {"operator_labels": labels_digest(operator_labels), "label_fraction": label_fraction}
            if operator_labels is not None
            else {}
        ),
    }
    if "sim_state" in dataset.infos:  # a robot's dataset cannot tell how deep a false positive's peg was
        figures["pair_false_positives_by_depth"] = _by_depth(pair_says, labels, _insertion_depths(dataset, rows))
    write_json(out / FIGURES_FILE, figures)
    return figures


def _depth_range(low: float | None, high: float | None) -> str:
    """A depth interval in cm, as the table prints it."""
    if low is None and high is not None:
        return f"below {100 * high:g} cm"
    if high is None and low is not None:
        return f"{100 * low:g} cm and deeper"
    assert low is not None and high is not None  # the bins are bounded on at least one side
    return f"{100 * low:g} to {100 * high:g} cm"


def figures_table(figures: dict[str, Any]) -> str:
    """The held-out figures as a Markdown table, one row per classifier and one for the pair."""
    rows = [
        [name, *(rate_text(figures[name][key]) for key in ("accuracy", "false_positive_rate", "false_negative_rate"))]
        for name in ("first", "second", "pair")
    ]
    tables = [format_table(["classifier", "accuracy", "false-positive rate", "false-negative rate"], rows)]
    if "pair_false_positives_by_depth" in figures:
        depth_rows = [
            [
                _depth_range(row["depth_from_m"], row["depth_to_m"]),
                row["failure_images"],
                row["false_positives"],
                rate_text(row["false_positives"] / row["failure_images"] if row["failure_images"] else None),
            ]
            for row in figures["pair_false_positives_by_depth"]
        ]
        tables.append(format_table(["insertion depth", "failure images", "pair's false positives", "rate"], depth_rows))
    if "pair_by_episode" in figures:  # figures written before it was measured lack it
        tables.append(_episode_table(figures["pair_by_episode"]))
    if "pair_by_threshold" in figures:  # as above
        tables.append(_threshold_table(figures["pair_by_threshold"]))
    held_out = f"held out: {figures['held_out_images']} images, {figures['held_out_success_images']} of them success"
    if "operator_labels" in figures:
        labels = figures["operator_labels"]
        held_out += f"; trained also on {labels['count']} operator labels ({labels['success']} of them success)"
    return "\n\n".join([*tables, held_out])


def _episode_table(episodes: dict[str, Any]) -> str:
    """:func:`_by_episode`'s figures as a table: where the pair's first call of success ends each episode."""
    early = episodes["median_steps_early"]
    rows = [
        ["successful", episodes["success_episodes"], "at its success", episodes["called_at_success"]],
        [
            "successful",
            episodes["success_episodes"],
            "before it" + (f" (median {early:g} steps)" if early is not None else ""),
            episodes["called_early"],
        ],
        ["successful", episodes["success_episodes"], "never", episodes["missed"]],
        ["failed", episodes["failure_episodes"], "anywhere", episodes["called_on_failure"]],
    ]
    return format_table(["held-out episodes", "count", "the pair's first call of success", "episodes"], rows)


def _threshold_table(by_threshold: list[dict[str, Any]]) -> str:
    """The pair's held-out error rates at each of :data:`THRESHOLD_SWEEP`'s decision thresholds."""
    keys = ("accuracy", "false_positive_rate", "false_negative_rate")
    rows = [[f"{row['threshold']:g}", *(rate_text(row[key]) for key in keys)] for row in by_threshold]
    return format_table(["pair's decision threshold", "accuracy", "false-positive rate", "false-negative rate"], rows)
