"""``cfpred train-representation``: a baseline representation trained offline, with a held-out figure.

The held-out episodes are the dataset's last ``holdout_fraction`` (as for the GVF). The classifier learns
from minibatches with a fixed share of success images (``positive_fraction``; they are about 1 in 200
observations), and reports its accuracy on held-out success and failure images and their mean (balanced
accuracy); the pose regressor learns the relative pose divided by its per-component spread, and reports its
held-out RMSE in mm and degrees beside that of always answering the training mean. Once trained, each
feature's spread over (up to :data:`SCALE_IMAGES`) training images is kept with the model, the scale a
policy's state divides the features by. Training checkpoints every ``checkpoint_interval`` steps and a rerun
resumes exactly.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from cfpred.data import OfflineDataset
from cfpred.devices import torch_device
from cfpred.files import directory_lock, read_sealed, write_sealed
from cfpred.gvf.learner import TrainingDivergedError, dataset_fingerprint, holdout_episodes
from cfpred.manifest import claim_output
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.representations.model import RepresentationNet, RepresentationNetConfig, save
from cfpred.seeding import stream_rng

CHECKPOINT_FILE = "checkpoint.pt"
SCALE_IMAGES = 5_000
"""Training images the features' spread is measured on (a sample, drawn by the training's seed, when there
are more): enough for a standard deviation to about 1 %, at a few seconds of forward passes."""
MIN_FEATURE_STD = 1e-6
"""A feature whose spread is below this never varies (a ReLU unit that never fires): its scale is 1."""


def _rows(dataset: OfflineDataset, episodes: np.ndarray) -> np.ndarray:
    """The observation rows of ``episodes`` (each episode's observations, its last one included)."""
    starts = dataset.obs_index[np.isin(dataset.episode_index, episodes)]
    return np.union1d(starts, starts + 1)


def held_out_rows(dataset: OfflineDataset, holdout_fraction: float) -> np.ndarray:
    """The observation rows of the held-out episodes (the dataset's last ``holdout_fraction``)."""
    return _rows(dataset, holdout_episodes(dataset, holdout_fraction))


def _held_out_figures(
    model: RepresentationNet, images: np.ndarray, targets: np.ndarray, train_mean: np.ndarray
) -> dict[str, float]:
    """Balanced accuracy (classifier) or RMSE in mm and degrees (pose) on held-out images."""
    with torch.no_grad():
        outputs = torch.cat([model(torch.from_numpy(images[i : i + 512])) for i in range(0, len(images), 512)]).numpy()
    if model.config.kind == "classifier":
        predicted, actual = outputs[:, 0] > 0, targets[:, 0] > 0.5
        positives = float(predicted[actual].mean()) if actual.any() else float("nan")
        negatives = float((~predicted[~actual]).mean())
        return {
            "success_accuracy": positives,
            "failure_accuracy": negatives,
            "balanced_accuracy": float(np.nanmean([positives, negatives])),
            "held_out_success_images": int(actual.sum()),
            "held_out_images": len(actual),
        }
    scale = model.pose_scale.numpy()
    error, baseline = outputs * scale - targets, train_mean - targets
    return {
        "position_rmse_mm": float(1000 * np.sqrt((error[:, :3] ** 2).sum(axis=1).mean())),
        "rotation_rmse_deg": float(np.degrees(np.sqrt((error[:, 3:] ** 2).sum(axis=1).mean()))),
        "mean_answer_position_rmse_mm": float(1000 * np.sqrt((baseline[:, :3] ** 2).sum(axis=1).mean())),
        "mean_answer_rotation_rmse_deg": float(np.degrees(np.sqrt((baseline[:, 3:] ** 2).sum(axis=1).mean()))),
        "held_out_images": len(targets),
    }


def train_representation(
    dataset: OfflineDataset,
    out: Path,
    config: RepresentationTrainConfig,
    dataset_path: str = "",
    progress: bool = True,
    extra_labels: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Trains (or resumes) a representation into ``out`` and returns its held-out figures.

    Args:
        extra_labels: A classifier's further training images and their success labels, beside the dataset's
            training episodes (the operator's labels, :mod:`cfpred.robot.labels`); never held out.

    Raises:
        DirectoryLockedError: another process is writing ``out``.
        ValueError: the dataset has no image, or (classifier) no success or no failure image to learn from,
            ``out`` holds a checkpoint of another configuration, or extra labels for a pose regressor or of
            another image size.
    """
    with directory_lock(out):
        return _train(dataset, Path(out), config, dataset_path, progress, extra_labels)


def labels_digest(labels: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """How many extra labels a model learned from and the SHA-256 of their images and answers, which a model's
    config records so that another set of labels is another model."""
    import hashlib

    images, answers = labels
    digest = hashlib.sha256(np.ascontiguousarray(images).tobytes())
    digest.update(np.ascontiguousarray(answers).tobytes())
    return {"count": len(answers), "success": int(np.sum(answers)), "sha256": digest.hexdigest()}


def _train(
    dataset: OfflineDataset,
    out: Path,
    config: RepresentationTrainConfig,
    dataset_path: str,
    progress: bool,
    extra_labels: tuple[np.ndarray, np.ndarray] | None,
) -> dict[str, Any]:
    """:func:`train_representation` under its lock."""
    from tqdm import tqdm

    if "image" not in dataset.observations:
        raise ValueError("the dataset has no images (collected with observe_image=False)")
    out = Path(out)
    claim_output(out, "representation")
    out.mkdir(parents=True, exist_ok=True)
    images = dataset.observations["image"]
    held_out = holdout_episodes(dataset, config.holdout_fraction)
    train_rows = _rows(dataset, np.setdiff1d(np.arange(dataset.num_episodes), held_out))
    test_rows = held_out_rows(dataset, config.holdout_fraction)
    if extra_labels is not None:
        if config.kind != "classifier":
            raise ValueError("extra labels are success labels: they train a classifier, not a pose regressor")
        extra_images, extra_answers = extra_labels
        if extra_images.shape[1:] != images.shape[1:]:
            raise ValueError(f"the extra labels' images are {extra_images.shape[1:]}, the dataset's {images.shape[1:]}")
        train_rows = np.concatenate([train_rows, len(images) + np.arange(len(extra_answers))])
        images = np.concatenate([images, extra_images])
    if config.kind == "classifier":
        targets = dataset.infos["is_success"].astype(np.float32)[:, None]
        if extra_labels is not None:
            targets = np.concatenate([targets, extra_labels[1].astype(np.float32)[:, None]])
        positives, negatives = train_rows[targets[train_rows, 0] > 0.5], train_rows[targets[train_rows, 0] < 0.5]
        if len(positives) == 0 or len(negatives) == 0:
            raise ValueError(
                f"the training episodes hold {len(positives)} success and {len(negatives)} failure images: need both"
            )
    else:
        targets = dataset.infos["relative_pose"].astype(np.float32)
    device = torch_device(config.device)
    torch.manual_seed(config.seed)
    model = RepresentationNet(RepresentationNetConfig(kind=config.kind, image_size=images.shape[1]))
    train_mean = targets[train_rows].mean(axis=0)
    if config.kind == "pose":
        model.pose_scale.copy_(torch.from_numpy(targets[train_rows].std(axis=0) + 1e-6))
    model.to(device)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    generator = torch.Generator().manual_seed(config.seed)
    run_config = {
        "training": dataclasses.asdict(config),
        "dataset": str(Path(dataset_path).resolve()) if dataset_path else "",
        "dataset_fingerprint": dataset_fingerprint(dataset),
        **({"operator_labels": labels_digest(extra_labels)} if extra_labels is not None else {}),
    }
    step = 0
    checkpoint = out / CHECKPOINT_FILE
    if checkpoint.is_file():
        data = read_sealed(checkpoint, ValueError)
        try:
            state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)
        except Exception as error:  # torch, zipfile and pickle raise many types for a damaged file
            raise ValueError(
                f"checkpoint {checkpoint} is corrupt ({type(error).__name__}: {error}); remove it"
            ) from error
        if state["run_config"] != run_config:
            raise ValueError(f"{out} holds a checkpoint of another configuration or dataset; use another --out")
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        generator.set_state(state["generator"])
        step = state["step"]

    labels = 0 if extra_labels is None else len(extra_labels[1])
    labelled = len(images) - labels + np.arange(labels)  # the operator's rows, appended after the dataset's
    from_labels = round(config.label_fraction * config.batch_size) if labels else 0

    def minibatch() -> np.ndarray:
        if config.kind == "classifier":
            rest = config.batch_size - from_labels
            share = max(1, min(rest - 1, round(config.positive_fraction * rest)))
            pick = [
                (rows, torch.randint(len(rows), (n,), generator=generator).numpy())
                for rows, n in ((positives, share), (negatives, rest - share), (labelled, from_labels))
                if n
            ]
            return np.concatenate([rows[chosen] for rows, chosen in pick])
        return train_rows[torch.randint(len(train_rows), (config.batch_size,), generator=generator).numpy()]

    loss_function = nn.BCEWithLogitsLoss() if config.kind == "classifier" else nn.MSELoss()
    scale = model.pose_scale if config.kind == "pose" else torch.ones(1, device=device)
    with tqdm(total=config.steps, initial=step, desc=f"train-{config.kind}", unit="step", disable=not progress) as bar:
        while step < config.steps:
            rows = np.sort(minibatch())
            batch_images, batch_targets = (torch.from_numpy(array[rows]).to(device) for array in (images, targets))
            loss = loss_function(model(batch_images), batch_targets / scale)
            if not torch.isfinite(loss):
                raise TrainingDivergedError(
                    f"{config.kind} training diverged at step {step} (loss {loss.item()}): no model was written; "
                    f"the last checkpoint in {out} is from before it (try a smaller learning rate)"
                )
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            step += 1
            bar.update(1)
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if step % config.checkpoint_interval == 0 and step < config.steps:
                state = {
                    "run_config": run_config,
                    "model": model.state_dict(),
                    "optimiser": optimiser.state_dict(),
                    "generator": generator.get_state(),
                    "step": step,
                }
                buffer = io.BytesIO()
                torch.save(state, buffer)
                write_sealed(checkpoint, buffer.getvalue())
    model.cpu().eval()
    model.feature_scale.copy_(feature_scale(model, images[_scale_rows(train_rows, config.seed)]))
    figures = _held_out_figures(model, images[test_rows], targets[test_rows], train_mean)
    save(model, out, {**run_config, "held_out": figures})
    checkpoint.unlink(missing_ok=True)
    return figures


def _scale_rows(train_rows: np.ndarray, seed: int) -> np.ndarray:
    """At most :data:`SCALE_IMAGES` training rows, drawn without replacement by a generator of ``seed``."""
    if len(train_rows) <= SCALE_IMAGES:
        return train_rows
    chosen = stream_rng(seed, "feature-scale").choice(len(train_rows), SCALE_IMAGES, replace=False)
    return np.sort(train_rows[chosen])


def feature_scale(model: RepresentationNet, images: np.ndarray) -> torch.Tensor:
    """Each feature's standard deviation over ``images``, 1 where it is below :data:`MIN_FEATURE_STD` (a unit
    that never fires), as float32 (feature_dim,)."""
    spread = model.features_of(images).std(axis=0)
    return torch.from_numpy(np.where(spread < MIN_FEATURE_STD, 1.0, spread).astype(np.float32))


def describe(figures: dict[str, Any]) -> str:
    """One line of held-out figures, as the training command prints them."""
    if "balanced_accuracy" in figures:
        return (
            f"held-out balanced accuracy {figures['balanced_accuracy']:.3f} (success images "
            f"{figures['success_accuracy']:.3f} of {figures['held_out_success_images']}, failure images "
            f"{figures['failure_accuracy']:.3f} of {figures['held_out_images'] - figures['held_out_success_images']})"
        )
    return (
        f"held-out RMSE {figures['position_rmse_mm']:.1f} mm and {figures['rotation_rmse_deg']:.2f} deg "
        f"(answering the training mean: {figures['mean_answer_position_rmse_mm']:.1f} mm and "
        f"{figures['mean_answer_rotation_rmse_deg']:.2f} deg) over {figures['held_out_images']} images"
    )
