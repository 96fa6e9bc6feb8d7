"""The operator's success labels: each success call of the classifier pair that the operator confirmed or
overruled during a robot run, with the image the pair judged, kept to train the pair again.

HIL-SERL's operator labels the episodes its classifier gets wrong; here the operator answers the one
question the pair's errors make costly, "is the peg in?", each time the pair ends an episode in success
(``train-policy --robot ... --review-success``). An overruled call is a failure image the pair took for
success (the kind of image a grasp it never saw produces); a confirmed one, a success image, as is the image
of a success the pair missed that the operator called with the success key (``--success-key``). All go back
into the pair's training data with ``train-success-classifier --operator-labels RUN``.

One file per training episode, ``RUN/operator_labels/episode_NNNNNN.npz`` (``image``: uint8 H x W x 3,
``inserted``: the operator's answer), written whole: a resumed run that plays an episode again writes the
same name, so no label is counted twice.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cfpred.files import write_bytes

LABELS_DIR = "operator_labels"
"""The labels' directory inside a run directory."""


class LabelError(ValueError):
    """An operator-label file is missing, damaged or not a label."""


def record_label(run_dir: Path, episode: int, image: np.ndarray, inserted: bool) -> Path:
    """Writes the operator's answer for training episode ``episode`` (0-based) and the image the pair judged.

    Raises:
        ValueError: the image is not an RGB uint8 array.
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"an operator label's image must be uint8 H x W x 3, got {image.dtype} {image.shape}")
    buffer = io.BytesIO()
    np.savez(buffer, image=image, inserted=np.bool_(inserted))
    path = Path(run_dir) / LABELS_DIR / f"episode_{episode:06d}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, buffer.getvalue())
    return path


def load_labels(run_dirs: Sequence[Path], image_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Every operator label of the runs ``run_dirs``: images (N x S x S x 3 uint8) and answers (N bool).

    Raises:
        LabelError: a run has no labels, a file is damaged, or an image is not ``image_size`` square.
    """
    images, answers = [], []
    for run_dir in run_dirs:
        files = sorted((Path(run_dir) / LABELS_DIR).glob("episode_*.npz"))
        if not files:
            raise LabelError(
                f"{run_dir} holds no operator labels ({LABELS_DIR}/): train it with --review-success to collect them"
            )
        for path in files:
            try:
                with np.load(path) as data:
                    image, inserted = data["image"], bool(data["inserted"])
            except (OSError, ValueError, KeyError, zipfile.BadZipFile) as error:
                raise LabelError(f"operator label {path} is damaged ({error}): remove it") from error
            if image.shape != (image_size, image_size, 3) or image.dtype != np.uint8:
                raise LabelError(
                    f"operator label {path} holds a {image.dtype} {image.shape} image; the classifiers read "
                    f"uint8 ({image_size}, {image_size}, 3)"
                )
            images.append(image)
            answers.append(inserted)
    return np.stack(images), np.array(answers, dtype=bool)
