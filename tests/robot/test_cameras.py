"""The cameras' frame conversion, and the RealSense camera's use of librealsense against a stand-in of
``pyrealsense2`` at that boundary (the devices themselves need the hardware)."""

from __future__ import annotations

import sys
import time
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


class _Frames:
    """A frameset as librealsense's pipeline returns it: an empty one (nothing arrived) is false."""

    def __init__(self, timestamp_ms: float | None, domain: str = "global_time") -> None:
        self._timestamp_ms, self._domain = timestamp_ms, domain

    def __bool__(self) -> bool:
        return self._timestamp_ms is not None

    def get_color_frame(self):
        return types.SimpleNamespace(
            get_data=lambda: np.full((480, 640, 3), 7, dtype=np.uint8),
            get_timestamp=lambda: self._timestamp_ms,
            get_frame_timestamp_domain=lambda: self._domain,
        )


class _Pipeline:
    """librealsense's pipeline as far as the camera uses it: stop() on a stopped pipeline raises, as
    librealsense's does; ``arrived`` is the frameset poll_for_frames hands out once (none by default),
    ``stalls`` frames time out first, and a frame waited for is captured now on the host's clock."""

    def __init__(self) -> None:
        self.running, self.starts, self.stalls, self.waits = False, 0, 0, 0
        self.arrived = _Frames(None)
        self.domain = "global_time"

    def start(self, config) -> None:
        self.running, self.starts = True, self.starts + 1

    def stop(self) -> None:
        if not self.running:
            raise RuntimeError("stop() cannot be called before start()")
        self.running = False

    def poll_for_frames(self) -> _Frames:
        arrived, self.arrived = self.arrived, _Frames(None)
        return arrived

    def wait_for_frames(self, timeout_ms: int) -> _Frames:
        self.waits += 1
        if self.stalls:
            self.stalls -= 1
            raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
        return _Frames(1000 * time.time(), self.domain)


@pytest.fixture
def realsense(monkeypatch: pytest.MonkeyPatch) -> _Pipeline:
    pipeline = _Pipeline()
    config = types.SimpleNamespace(enable_device=lambda serial: None, enable_stream=lambda *args: None)
    module = types.SimpleNamespace(
        config=lambda: config,
        pipeline=lambda: pipeline,
        stream=types.SimpleNamespace(color=0),
        format=types.SimpleNamespace(rgb8=0),
        timestamp_domain=types.SimpleNamespace(
            global_time="global_time", system_time="system_time", hardware_clock="hardware_clock"
        ),
    )
    monkeypatch.setitem(sys.modules, "pyrealsense2", module)
    return pipeline


def test_a_frame_that_arrived_is_taken_without_waiting_and_stamped_when_captured(realsense: _Pipeline) -> None:
    camera = RealSenseCamera(84)
    sent = time.monotonic()
    realsense.arrived = _Frames(1000 * (time.time() - 0.05))  # captured 50 ms ago (librealsense's global time)
    camera.frame()
    assert realsense.waits == 0
    assert camera.frame_time == pytest.approx(sent - 0.05, abs=0.002)
    before = time.monotonic()
    camera.frame()  # nothing new since: it waits for the next frame
    assert realsense.waits == 1 and before - 0.001 <= camera.frame_time <= time.monotonic()  # 1 ms: two clocks


def test_a_frame_stamped_only_on_the_cameras_clock_gets_its_arrival_time(realsense: _Pipeline) -> None:
    camera = RealSenseCamera(84)
    realsense.arrived = _Frames(123.0, domain="hardware_clock")  # the camera's own clock: not the host's
    before = time.monotonic()
    camera.frame()
    assert before <= camera.frame_time <= time.monotonic()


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
