"""The settings of a representation's training: light on purpose (no torch), for the command line."""

from __future__ import annotations

import dataclasses
from typing import Literal

from cfpred.devices import DEFAULT_DEVICE, check_device_name

RepresentationKind = Literal["classifier", "pose"]
KINDS: dict[str, int] = {"classifier": 1, "pose": 6}
"""Each kind and its head's outputs: the success logit, or the relative pose (position, rotation vector)."""


@dataclasses.dataclass(frozen=True)
class RepresentationTrainConfig:
    """Everything that decides a representation's training (saved in its ``config.json``).

    Attributes:
        kind: ``classifier`` (success vs failure images) or ``pose`` (the relative pose from the image).
        steps: Gradient steps.
        batch_size: Images per step.
        positive_fraction: The classifier's share of success images in each minibatch (success images are
            about 1 in 200 of a dataset's images, so a share well above that makes the classifier see them
            at all; the rest are failure images). The pose regressor ignores it.
        label_fraction: The classifier's share of each minibatch drawn from the operator's labels, when it
            has any (:mod:`cfpred.robot.labels`), before the success and failure shares split the rest; 0
            mixes them into the dataset's images, where a hundred labels beside 20,000 images are rarely
            drawn (docs/real_robot.md, *Labels at drawn grasps*).
        learning_rate: Adam's step size.
        holdout_fraction: Fraction of the episodes (the last ones) kept out for the held-out figure.
        checkpoint_interval: Steps between checkpoints.
        seed: Seed of the initial weights and of the minibatches.
        device: Where the network trains: ``cpu``, ``cuda`` or ``cuda:N`` (``cfpred.devices``); the model is
            saved, scored and used on the CPU.
    """

    kind: RepresentationKind
    steps: int = 5_000
    batch_size: int = 64
    positive_fraction: float = 0.5
    label_fraction: float = 0.0
    learning_rate: float = 3e-4
    holdout_fraction: float = 0.1
    checkpoint_interval: int = 1_000
    seed: int = 0
    device: str = DEFAULT_DEVICE

    def __post_init__(self) -> None:
        check_device_name(self.device)
        if self.kind not in KINDS:
            raise ValueError(f"unknown representation kind {self.kind!r}; choose one of {', '.join(KINDS)}")
        for name in ("steps", "batch_size", "checkpoint_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 < self.positive_fraction < 1:
            raise ValueError(f"positive_fraction must be in (0, 1), got {self.positive_fraction}")
        if not 0 <= self.label_fraction < 1:
            raise ValueError(f"label_fraction must be in [0, 1), got {self.label_fraction}")
        if not 0 < self.holdout_fraction < 1:
            raise ValueError(f"holdout_fraction must be in (0, 1), got {self.holdout_fraction}")
