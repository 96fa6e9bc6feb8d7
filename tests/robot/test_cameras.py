"""The cameras' frame conversion, and the RealSense camera's use of librealsense against a stand-in of
``pyrealsense2`` at that boundary (the devices themselves need the hardware)."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from cfpred.robot.cameras import RealSenseCamera, square_rgb
from cfpred.robot.driver import CameraFault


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


class _Pipeline:
    """librealsense's pipeline as far as the camera uses it: stop() on a stopped pipeline raises, as
    librealsense's does; ``stalls`` frames time out first."""

    def __init__(self) -> None:
        self.running, self.starts, self.stalls = False, 0, 0

    def start(self, config) -> None:
        self.running, self.starts = True, self.starts + 1

    def stop(self) -> None:
        if not self.running:
            raise RuntimeError("stop() cannot be called before start()")
        self.running = False

    def wait_for_frames(self, timeout_ms: int):
        if self.stalls:
            self.stalls -= 1
            raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
        frame = types.SimpleNamespace(get_data=lambda: np.full((480, 640, 3), 7, dtype=np.uint8))
        return types.SimpleNamespace(get_color_frame=lambda: frame)


@pytest.fixture
def realsense(monkeypatch: pytest.MonkeyPatch) -> _Pipeline:
    pipeline = _Pipeline()
    config = types.SimpleNamespace(enable_device=lambda serial: None, enable_stream=lambda *args: None)
    module = types.SimpleNamespace(
        config=lambda: config,
        pipeline=lambda: pipeline,
        stream=types.SimpleNamespace(color=0),
        format=types.SimpleNamespace(rgb8=0),
    )
    monkeypatch.setitem(sys.modules, "pyrealsense2", module)
    return pipeline


def test_a_realsense_camera_closed_twice_stops_its_stream_once(realsense: _Pipeline) -> None:
    # The env closes its camera, then the Franka cell closes it again (issue 26: librealsense raised).
    camera = RealSenseCamera(84)
    camera.close()
    camera.close()
    assert not realsense.running


def test_a_stalled_stream_is_restarted_once_then_a_camera_fault(realsense: _Pipeline) -> None:
    camera = RealSenseCamera(84)
    realsense.stalls = 1
    assert camera.frame().shape == (84, 84, 3) and realsense.starts == 2
    realsense.stalls = 2
    with pytest.raises(CameraFault, match="no frame in 200 ms"):
        camera.frame()
