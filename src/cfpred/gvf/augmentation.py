"""Random-shift image augmentation (DrQ: Kostrikov et al. 2020, "Image augmentation is all you need").

Each image is padded by ``pad`` pixels on every side, repeating its border pixels, and cropped back to its
size at an offset drawn uniformly from ``[0, 2 * pad]`` in each direction: the scene moves by up to
``pad`` pixels, as a camera mounted a little differently would see it. DrQ uses a pad of 4 on 84-pixel
images, the size cfpred collects.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def random_shift(images: torch.Tensor, pad: int, rng: np.random.Generator) -> torch.Tensor:
    """Shift every image of a batch by its own random offset of up to ``pad`` pixels.

    Args:
        images: (B, H, W, C) images, uint8 or float.
        pad: Largest shift in pixels; 0 returns ``images`` unchanged.
        rng: The source of the offsets (one (row, column) pair per image).

    Returns:
        (B, H, W, C) float32 images with the values of ``images`` (0 to 255 for uint8 input).
    """
    if pad < 0:
        raise ValueError(f"pad must be >= 0, got {pad}")
    if pad == 0:
        return images
    if images.ndim != 4:
        raise ValueError(f"images must be (B, H, W, C), got shape {tuple(images.shape)}")
    batch, height, width, _ = images.shape
    channels_first = images.permute(0, 3, 1, 2).to(torch.float32)
    padded = F.pad(channels_first, (pad, pad, pad, pad), mode="replicate").permute(0, 2, 3, 1)
    device = images.device
    offsets = torch.from_numpy(rng.integers(0, 2 * pad + 1, size=(batch, 2))).to(device)
    rows = offsets[:, 0, None] + torch.arange(height, device=device)  # (B, H)
    columns = offsets[:, 1, None] + torch.arange(width, device=device)  # (B, W)
    return padded[torch.arange(batch, device=device)[:, None, None], rows[:, :, None], columns[:, None, :]]
