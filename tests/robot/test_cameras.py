"""The cameras' frame conversion (the devices themselves need the hardware)."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.robot.cameras import square_rgb


def test_frames_become_the_centre_square_averaged_down() -> None:
    frame = np.zeros((480, 640, 3), dtype=np.uint8)
    frame[:, 80:560] = 200  # the centre 480 x 480 square
    square = square_rgb(frame, 84)
    assert square.shape == (84, 84, 3) and square.dtype == np.uint8
    assert np.all(square == 200)
    gradient = np.tile(np.arange(256, dtype=np.uint8)[None, :, None], (256, 1, 3))
    halved = square_rgb(gradient, 128)
    np.testing.assert_array_equal(halved[0, :, 0], np.rint(np.arange(0.5, 256, 2)).astype(np.uint8))


def test_frames_that_are_not_rgb_or_too_small_are_refused() -> None:
    with pytest.raises(ValueError, match="uint8"):
        square_rgb(np.zeros((100, 100), dtype=np.uint8), 84)
    with pytest.raises(ValueError, match="smaller"):
        square_rgb(np.zeros((60, 80, 3), dtype=np.uint8), 84)
