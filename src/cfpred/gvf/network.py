"""The GVF network phi(I_t, J_t, a_{t-1}) and the behaviour discriminator g(a, s)."""

from __future__ import annotations

import dataclasses
from typing import Any

import torch
from torch import nn


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Shape of the GVF network.

    Attributes:
        image_size: Side of the square RGB image input, or None for vector-only observations.
        joint_dim: Length of the joint-angle input.
        action_dim: Length of the previous-action input (and of actions).
        num_outputs: Outputs (one per gamma and cumulant component).
        hidden_size: Width of the fully connected layers.
        layer_norm: Layer normalisation after each hidden linear layer of the head (before its ReLU).
        conv_channels: Channels of the three conv layers. Half the DQN trunk's (32, 64, 64) by default:
            3x cheaper to train on 2 CPU cores (20 vs 58 ms per forward and backward of 128 images) and as
            fast at batch 1.
        read_joints: Whether the joint angles enter the MLP (the paper's phi(I_t, J_t, a_{t-1})); without
            them the pose must come from the image (``joint_dim`` still checks the observations' shape).
    """

    image_size: int | None
    joint_dim: int
    action_dim: int
    num_outputs: int
    hidden_size: int = 256
    layer_norm: bool = False
    conv_channels: tuple[int, int, int] = (16, 32, 32)
    read_joints: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "conv_channels", tuple(int(c) for c in self.conv_channels))

    def to_config(self) -> dict[str, Any]:
        """A JSON-serialisable description."""
        return dataclasses.asdict(self)


class ImageEncoder(nn.Module):
    """Convolutional encoder of uint8 (B, H, W, 3) images: the DQN trunk's layout (Mnih et al. 2015)."""

    def __init__(self, image_size: int, output_size: int, channels: tuple[int, int, int] = (16, 32, 32)) -> None:
        super().__init__()
        c1, c2, c3 = channels
        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(c1, c2, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(c2, c3, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.linear = nn.Sequential(nn.Linear(flat, output_size), nn.ReLU())

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Features (B, output_size) of images scaled from [0, 255] to [0, 1] inside the model."""
        # A fresh float copy scaled in place: one pass fewer over the batch, and the caller's tensor untouched.
        x = images.permute(0, 3, 1, 2).to(torch.float32, copy=True).mul_(1.0 / 255.0)
        return self.linear(self.conv(x))


def _hidden_layer(inputs: int, outputs: int, layer_norm: bool) -> list[nn.Module]:
    """Linear, then LayerNorm when asked, then ReLU (without LayerNorm the layout of saved models)."""
    norm: list[nn.Module] = [nn.LayerNorm(outputs)] if layer_norm else []
    return [nn.Linear(inputs, outputs), *norm, nn.ReLU()]


class GVFNetwork(nn.Module):
    """phi(I_t, J_t, a_{t-1}): image features concatenated with normalised joints and previous action, then an MLP.

    Joint normalisation (dataset mean and standard deviation) lives in buffers, so a saved network is usable
    as it is. Outputs are in the learner's normalised units (see :class:`cfpred.gvf.model.GVFModel`).
    """

    joint_mean: torch.Tensor
    joint_std: torch.Tensor

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        hidden = config.hidden_size
        self.encoder = ImageEncoder(config.image_size, hidden, config.conv_channels) if config.image_size else None
        if not (config.read_joints or self.encoder):
            raise ValueError("a GVF network that reads no joints needs images")
        trunk_in = (hidden if self.encoder else 0) + (config.joint_dim if config.read_joints else 0) + config.action_dim
        self.head = nn.Sequential(
            *_hidden_layer(trunk_in, hidden, config.layer_norm),
            *_hidden_layer(hidden, hidden, config.layer_norm),
            nn.Linear(hidden, config.num_outputs),
        )
        self.register_buffer("joint_mean", torch.zeros(config.joint_dim))
        self.register_buffer("joint_std", torch.ones(config.joint_dim))

    def state_features(
        self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor
    ) -> torch.Tensor:
        """The concatenated input of the MLP: [image features, normalised joints (unless the config reads
        none), previous action]."""
        parts = (
            [(joints - self.joint_mean) / self.joint_std, prev_actions] if self.config.read_joints else [prev_actions]
        )
        if self.encoder is not None:
            if images is None:
                raise ValueError("this GVF network needs images")
            parts.insert(0, self.encoder(images))
        return torch.cat(parts, dim=-1)

    def forward(self, images: torch.Tensor | None, joints: torch.Tensor, prev_actions: torch.Tensor) -> torch.Tensor:
        """Normalised predictions (B, num_outputs)."""
        return self.head(self.state_features(images, joints, prev_actions))


class BehaviourDiscriminator(nn.Module):
    """g(a, s): the probability that action a at state s came from the dataset rather than from uniform eta.

    Its input is the GVF network's state features (detached: the discriminator does not shape the GVF's
    representation), the action, and the action minus the previous action (both controllers and the demon
    are naturally described relative to a_{t-1}). It outputs the logit log(g / (1 - g)), which is exactly
    log(mu / eta) by the density-ratio trick, so mu_hat is formed in log space without dividing by 1 - g.
    """

    def __init__(self, state_feature_dim: int, action_dim: int, hidden_size: int = 256) -> None:
        super().__init__()
        self.action_dim = action_dim
        self.net = nn.Sequential(
            nn.Linear(state_feature_dim + 2 * action_dim, hidden_size),
            nn.ReLU(),
            nn.Linear(hidden_size, hidden_size),
            nn.ReLU(),
            nn.Linear(hidden_size, 1),
        )

    def forward(self, state_features: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Logits (B,) of g(a, s)."""
        prev_actions = state_features[:, -self.action_dim :]
        return self.net(torch.cat([state_features, actions, actions - prev_actions], dim=-1)).squeeze(-1)
