"""Success without ground truth: the terminal reward of the real robot from two image classifiers.

The paper trains two success classifiers independently and counts an episode a success only when both
agree, so that one classifier's false positive does not reward the policy. :class:`ClassifierPair` loads two
``classifier`` representation models (``cfpred train-representation --kind classifier``, trained with
different seeds) and answers for one wrist image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from cfpred.representations.model import RepresentationError, load

DECISION_THRESHOLD = 0.5
"""Probability of success above which a classifier says success."""


class SuccessDetector(Protocol):
    """Says from a wrist image whether the peg is inserted."""

    image_size: int

    def __call__(self, image: np.ndarray) -> bool:
        """Whether ``image`` (H, W, 3) uint8 shows success."""
        ...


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

    def __call__(self, image: np.ndarray) -> bool:
        """Whether both classifiers see success in ``image``."""
        if image.shape != (self.image_size, self.image_size, 3):
            raise ValueError(
                f"the classifiers read {self.image_size}x{self.image_size} RGB images, got shape {image.shape}"
            )
        return bool(np.all(self.probabilities(image[None])[0] > DECISION_THRESHOLD))
