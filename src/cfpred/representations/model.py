"""A representation network: the GVF's image encoder, a 24-unit feature layer, and a task head.

Files: ``model.pt`` (weights) and ``config.json`` (the kind, the network's shape, the training config, the
dataset's fingerprint and the held-out figures), each written through a temporary file.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from cfpred.files import atomic_path, check_digest, read_versioned_json, sha256_of, write_json
from cfpred.gvf.network import ImageEncoder
from cfpred.manifest import ManifestError, check_manifest, write_manifest
from cfpred.representations.config import KINDS, RepresentationKind

FORMAT_VERSION = 3  # 2: the weights' digest in config.json; 3: the features' scale in the weights
WEIGHTS_FILE, CONFIG_FILE = "model.pt", "config.json"


class RepresentationError(ValueError):
    """A representation model directory is missing, incomplete or of another kind or image size."""


@dataclasses.dataclass(frozen=True)
class RepresentationNetConfig:
    """Shape of a representation network.

    Attributes:
        kind: ``classifier`` or ``pose``.
        image_size: Side of the square RGB image.
        feature_dim: Width of the second-to-last layer, the policy's state (24: psi's width).
        hidden_size: Width of the encoder's output.
        conv_channels: The encoder's conv channels (the GVF's by default).
    """

    kind: RepresentationKind
    image_size: int
    feature_dim: int = 24
    hidden_size: int = 256
    conv_channels: tuple[int, int, int] = (16, 32, 32)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown representation kind {self.kind!r}; choose one of {', '.join(KINDS)}")
        object.__setattr__(self, "conv_channels", tuple(int(c) for c in self.conv_channels))


class RepresentationNet(nn.Module):
    """image -> encoder -> ReLU(Linear(., feature_dim)) = the features -> Linear(., outputs) = the head.

    ``pose_scale`` (a buffer) is what the pose head's targets were divided by, so that
    :meth:`predict_pose` answers in metres and radians. ``feature_scale`` (a buffer) is each feature's
    standard deviation over training images (1 for a unit that never varies), which a policy's state divides
    the features by, so that they are of order one as psi is (:class:`cfpred.rl.states.ImageModelFeatures`).
    """

    pose_scale: torch.Tensor
    feature_scale: torch.Tensor

    def __init__(self, config: RepresentationNetConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = ImageEncoder(config.image_size, config.hidden_size, config.conv_channels)
        self.feature_layer = nn.Sequential(nn.Linear(config.hidden_size, config.feature_dim), nn.ReLU())
        self.head = nn.Linear(config.feature_dim, KINDS[config.kind])
        self.register_buffer("pose_scale", torch.ones(6))
        self.register_buffer("feature_scale", torch.ones(config.feature_dim))

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """The second-to-last layer (B, feature_dim) of uint8 images (B, H, W, 3)."""
        return self.feature_layer(self.encoder(images))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """The head's outputs (B, outputs): a logit, or the scaled pose."""
        return self.head(self.features(images))

    @torch.no_grad()
    def features_of(self, images: np.ndarray, chunk: int = 512) -> np.ndarray:
        """The features of one image (H, W, 3) or a batch (N, H, W, 3), float32, in chunks."""
        single = images.ndim == 3
        batch = images[None] if single else images
        parts = [
            self.features(torch.from_numpy(np.ascontiguousarray(batch[i : i + chunk]))).numpy()
            for i in range(0, len(batch), chunk)
        ]
        features = np.concatenate(parts).astype(np.float32)
        return features[0] if single else features


def save(model: RepresentationNet, directory: Path, extra_config: dict[str, Any]) -> None:
    """Writes ``model.pt`` and then ``config.json`` into ``directory``, each whole."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_path(directory / WEIGHTS_FILE) as weights:
        torch.save(model.state_dict(), weights)
    write_json(
        directory / CONFIG_FILE,
        {
            "format_version": FORMAT_VERSION,
            "network": dataclasses.asdict(model.config),
            **extra_config,
            "weights_sha256": sha256_of(directory / WEIGHTS_FILE),
        },
    )
    write_manifest(directory, "representation", [WEIGHTS_FILE, CONFIG_FILE])


def load(directory: Path | str, kind: RepresentationKind | None = None) -> tuple[RepresentationNet, dict[str, Any]]:
    """The model in ``directory`` (in eval mode) and its config.

    Raises:
        RepresentationError: files missing, corrupt or of another format, or a model of another ``kind``.
    """
    directory = Path(directory)
    path = directory / CONFIG_FILE
    if not path.is_file() or not (directory / WEIGHTS_FILE).is_file():
        raise RepresentationError(
            f"{directory} is not a finished representation model (needs {CONFIG_FILE} and {WEIGHTS_FILE}); "
            "train one with `cfpred train-representation`"
        )
    try:
        check_manifest(directory, "representation", required=(WEIGHTS_FILE, CONFIG_FILE))
    except ManifestError as problem:
        raise RepresentationError(str(problem)) from problem
    config = read_versioned_json(path, FORMAT_VERSION, RepresentationError)
    network = RepresentationNetConfig(**config["network"])
    if kind is not None and network.kind != kind:
        raise RepresentationError(f"{directory} holds a {network.kind} model, not a {kind} model")
    check_digest(directory / WEIGHTS_FILE, config.get("weights_sha256"), RepresentationError)
    model = RepresentationNet(network)
    try:
        model.load_state_dict(torch.load(directory / WEIGHTS_FILE, map_location="cpu", weights_only=True))
    except (RuntimeError, EOFError, OSError) as error:
        raise RepresentationError(
            f"{directory / WEIGHTS_FILE} does not match {CONFIG_FILE} or is corrupt: {error}"
        ) from error
    return model.eval(), config
