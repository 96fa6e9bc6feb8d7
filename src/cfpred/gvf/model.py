"""A trained GVF model: networks, output scaling and questions; saved as weights plus the JSON config."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from cfpred.files import atomic_path, check_digest, read_versioned_json, sha256_of, write_json
from cfpred.gvf.network import GVFNetwork, NetworkConfig
from cfpred.gvf.questions import GVFQuestions
from cfpred.manifest import ManifestError, check_manifest, write_manifest

MODEL_FORMAT_VERSION = 2  # 2: the weights' digest in config.json
WEIGHTS_FILE = "model.pt"
CONFIG_FILE = "config.json"


_PREDICT_CHUNK = 256  # observations per forward pass in ``GVFModel.predict``


class GVFModelError(ValueError):
    """A model directory is missing, incomplete, or does not match what it is used with."""


class GVFModel(nn.Module):
    """Maps observations (image, joints, previous action) to psi, the counterfactual predictions.

    Internally each network predicts psi divided by ``output_scale`` (per entry: the cumulant component's
    standard deviation over the training data divided by 1 - gamma), so that every output is of order one
    whatever its discount; :meth:`forward` multiplies the scale back, so psi is in the cumulant's units
    (metres and radians for the default cumulant, summed over the discounted horizon).

    Args:
        questions: The GVF questions answered.
        network: Shape of the network(s); ``num_outputs`` is that of one network.
        separate_networks: One network per gamma instead of one for all.
    """

    output_scale: torch.Tensor

    def __init__(self, questions: GVFQuestions, network: NetworkConfig, separate_networks: bool = False) -> None:
        super().__init__()
        self.questions = questions
        self.separate_networks = separate_networks
        count = len(questions.gammas) if separate_networks else 1
        per_network = questions.cumulant_dim if separate_networks else questions.num_outputs
        if network.num_outputs != per_network:
            raise ValueError(f"network.num_outputs must be {per_network}, got {network.num_outputs}")
        self.network_config = network
        self.networks = nn.ModuleList(GVFNetwork(network) for _ in range(count))
        self.register_buffer("output_scale", torch.ones(questions.num_outputs))
        self.data_env_kwargs: dict[str, Any] = {}
        """The env settings of the data the model was trained on (``cfpred collect``'s), set by :func:`load`:
        the online env must use the same (:func:`cfpred.rl.wrappers.make_online_env`)."""

    @property
    def gvf_networks(self) -> list[GVFNetwork]:
        """The networks (one, or one per gamma), typed: ``networks`` is the ModuleList that holds them."""
        return [cast(GVFNetwork, network) for network in self.networks]

    @property
    def image_size(self) -> int | None:
        """Side of the image input, or None."""
        return self.network_config.image_size

    def state_features(
        self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor
    ) -> torch.Tensor:
        """The first network's MLP input (what the behaviour discriminator sees)."""
        return self.gvf_networks[0].state_features(images, joints, prev_actions)

    def forward_normalised(
        self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor
    ) -> torch.Tensor:
        """psi / output_scale, (B, num_outputs)."""
        return torch.cat([network(images, joints, prev_actions) for network in self.gvf_networks], dim=-1)

    def forward_normalised_with_features(
        self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(psi / output_scale, the first network's state features), running each encoder once."""
        first, *others = self.gvf_networks
        features = first.state_features(images, joints, prev_actions)
        outputs = [first.head(features)] + [network(images, joints, prev_actions) for network in others]
        return torch.cat(outputs, dim=-1), features

    def forward(self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor) -> torch.Tensor:
        """psi in the cumulant's units, (B, num_outputs)."""
        return self.forward_normalised(images, joints, prev_actions) * self.output_scale

    @torch.no_grad()
    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """psi for one observation dict (returns (num_outputs,)) or a batch of them (returns (B, num_outputs)).

        The dict needs ``joints`` and ``prev_action``, and ``image`` (uint8, H x W x 3) for an image model.
        Any batch size works: large ones are evaluated in chunks of 256.
        """
        joints = np.asarray(observation["joints"], dtype=np.float32)
        single = joints.ndim == 1
        expected = {"joints": self.network_config.joint_dim, "prev_action": self.network_config.action_dim}
        arrays = {}
        for key, dim in expected.items():
            value = np.asarray(observation[key], dtype=np.float32)
            value = value[None] if single else value
            if value.ndim != 2 or value.shape[1] != dim:
                raise ValueError(f"{key} must have shape ({dim},) or (B, {dim}), got {np.shape(observation[key])}")
            arrays[key] = torch.from_numpy(value)
        images = None
        if self.image_size:
            image = np.asarray(observation["image"])
            image = image[None] if single else image
            if image.shape[1:] != (self.image_size, self.image_size, 3) or image.dtype != np.uint8:
                raise ValueError(
                    f"image must be uint8 ({self.image_size}, {self.image_size}, 3) per observation, "
                    f"got {image.dtype} {image.shape[1:]}"
                )
            images = torch.from_numpy(image)
        # Large batches go through in chunks, so that memory stays bounded (a dataset's worth of images).
        psi = np.concatenate(
            [
                self(
                    None if images is None else images[i : i + _PREDICT_CHUNK],
                    arrays["joints"][i : i + _PREDICT_CHUNK],
                    arrays["prev_action"][i : i + _PREDICT_CHUNK],
                ).numpy()
                for i in range(0, len(arrays["joints"]), _PREDICT_CHUNK)
            ]
        )
        return psi[0] if single else psi

    def to_config(self) -> dict[str, Any]:
        """The JSON config that rebuilds this model (without weights)."""
        return {
            "format_version": MODEL_FORMAT_VERSION,
            "questions": self.questions.to_config(),
            "network": self.network_config.to_config(),
            "separate_networks": self.separate_networks,
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> GVFModel:
        """Builds an untrained model from :meth:`to_config` output."""
        return cls(
            GVFQuestions.from_config(config["questions"]),
            NetworkConfig(**config["network"]),
            bool(config["separate_networks"]),
        )


def save(model: GVFModel, directory: Path, extra_config: dict[str, Any] | None = None) -> None:
    """Writes ``model.pt`` and then ``config.json`` into ``directory``, each whole."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_path(directory / WEIGHTS_FILE) as weights:
        torch.save(model.state_dict(), weights)
    digest = {"weights_sha256": sha256_of(directory / WEIGHTS_FILE)}
    write_json(directory / CONFIG_FILE, {**model.to_config(), **(extra_config or {}), **digest})
    write_manifest(directory, "gvf", [WEIGHTS_FILE, CONFIG_FILE])


def read_config(directory: Path) -> dict[str, Any]:
    """The JSON config of a finished model directory, checked with its weights against the manifest.

    Raises:
        GVFModelError: not a finished GVF model, or its config or weights were damaged or edited.
    """
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        raise GVFModelError(f"{directory} is not a GVF model directory: {CONFIG_FILE} is missing")
    try:
        check_manifest(directory, "gvf", required=(WEIGHTS_FILE, CONFIG_FILE))
    except ManifestError as problem:
        raise GVFModelError(str(problem)) from problem
    return read_versioned_json(path, MODEL_FORMAT_VERSION, GVFModelError)


def load(directory: Path | str) -> GVFModel:
    """Loads a trained model from a directory written by ``cfpred train-gvf``, in eval mode.

    Raises:
        GVFModelError: files are missing or do not match each other.
    """
    directory = Path(directory)
    weights = directory / WEIGHTS_FILE
    if (directory / CONFIG_FILE).is_file() and not weights.is_file():
        raise GVFModelError(
            f"{directory} has no {WEIGHTS_FILE}: training has not finished (resume it with "
            "`cfpred train-gvf` and the same arguments)"
        )
    config = read_config(directory)
    check_digest(weights, config.get("weights_sha256"), GVFModelError)
    try:
        model = GVFModel.from_config(config)
    except (KeyError, TypeError, ValueError) as error:
        raise GVFModelError(f"{directory / CONFIG_FILE} lacks or garbles what the model needs ({error!r})") from error
    model.data_env_kwargs = dict(config.get("dataset", {}).get("env_kwargs", {}))
    try:
        model.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
    except (RuntimeError, EOFError, OSError) as error:
        raise GVFModelError(f"{weights} does not match {CONFIG_FILE} or is corrupt: {error}") from error
    return model.eval()
