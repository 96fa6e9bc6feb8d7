"""Random-shift augmentation: each output is its input moved by at most the pad, borders repeated."""

import numpy as np
import pytest
import torch

from cfpred.gvf.augmentation import random_shift


def _images(batch: int = 6, size: int = 12) -> torch.Tensor:
    values = np.random.default_rng(0).integers(0, 256, size=(batch, size, size, 3), dtype=np.uint8)
    return torch.from_numpy(values)


def test_each_image_is_a_crop_of_its_border_padded_self():
    images, pad = _images(), 3
    shifted = random_shift(images, pad, np.random.default_rng(1))
    assert shifted.shape == images.shape and shifted.dtype == torch.float32
    padded = np.pad(images.numpy(), ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge").astype(np.float32)
    size = images.shape[1]
    for image, out in zip(padded, shifted.numpy()):
        crops = [image[r : r + size, c : c + size] for r in range(2 * pad + 1) for c in range(2 * pad + 1)]
        assert any(np.array_equal(crop, out) for crop in crops)


def test_offsets_differ_between_images_and_repeat_with_the_seed():
    images = _images(batch=32)
    first = random_shift(images, 4, np.random.default_rng(7))
    again = random_shift(images, 4, np.random.default_rng(7))
    assert torch.equal(first, again)
    moved = [not torch.equal(out, image.float()) for out, image in zip(first, images)]
    assert sum(moved) >= 28  # each image stays in place only at the centre offset, 1 draw in 81


def test_zero_pad_is_the_identity_and_bad_input_is_refused():
    images = _images()
    assert random_shift(images, 0, np.random.default_rng(0)) is images
    with pytest.raises(ValueError, match="pad must be >= 0"):
        random_shift(images, -1, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"\(B, H, W, C\)"):
        random_shift(images[0], 2, np.random.default_rng(0))
