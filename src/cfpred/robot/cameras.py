"""Wrist cameras as :class:`~cfpred.robot.driver.Camera`: Intel RealSense, or any UVC camera through OpenCV.

Both deliver the newest frame as square RGB of the policy's image size: the centre square of the
sensor's frame, resized with area averaging, and stamp it (``frame_time``) on ``time.monotonic``'s clock, the
Franka driver's, so that the env can refuse a frame older than the state it pairs it with. They need the
``robot`` extra (``pyrealsense2``, ``opencv-python-headless``); the core package imports neither.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cfpred.robot.driver import CameraFault

FRAME_TIMEOUT_MS = 200
"""How long a RealSense frame may take (ms, six frames at 30 frames/s) before the stream is restarted once."""


def square_rgb(frame: np.ndarray, size: int) -> np.ndarray:
    """The centre square of an (H, W, 3) uint8 RGB frame, resized to (size, size, 3) by area averaging.

    Raises:
        ValueError: the frame is not (H, W, 3) uint8, or smaller than ``size``.
    """
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"a camera frame must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
    side = min(frame.shape[:2])
    if side < size:
        raise ValueError(f"the camera's frames ({frame.shape[1]}x{frame.shape[0]}) are smaller than {size}x{size}")
    top, left = (frame.shape[0] - side) // 2, (frame.shape[1] - side) // 2
    square = frame[top : top + side, left : left + side].astype(np.float64)
    edges = np.linspace(0, side, size + 1).astype(int)
    rows = np.add.reduceat(square, edges[:-1], axis=0) / np.diff(edges)[:, None, None]
    pixels = np.add.reduceat(rows, edges[:-1], axis=1) / np.diff(edges)[None, :, None]
    return np.clip(np.rint(pixels), 0, 255).astype(np.uint8)


class OpenCVCamera:
    """A UVC camera through OpenCV's ``VideoCapture``.

    Args:
        index: The device index (``/dev/videoN``).
        size: Side of the square frames delivered.

    Raises:
        ImportError: OpenCV is not installed.
        RuntimeError: the device does not open.
    """

    def __init__(self, index: int, size: int) -> None:
        try:
            import cv2
        except ImportError as error:
            raise ImportError("the OpenCV camera needs opencv-python-headless: pip install 'cfpred[robot]'") from error
        self._cv2: Any = cv2
        self._capture = cv2.VideoCapture(index)
        if not self._capture.isOpened():
            raise CameraFault(f"no camera opens at index {index} (/dev/video{index})")
        # One frame of buffer: read() then returns the newest frame, not one queued while the arm moved.
        self._capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self.size = size
        self.frame_time: float | None = None

    def frame(self) -> np.ndarray:
        """The newest frame, stamped when ``read`` returned it (OpenCV does not say when it was captured: a
        frame is up to one frame period older than its stamp).

        Raises:
            CameraFault: the camera delivered nothing.
        """
        ok, bgr = self._capture.read()
        if not ok:
            raise CameraFault("the camera delivered no frame")
        self.frame_time = time.monotonic()
        return square_rgb(self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB), self.size)

    def close(self) -> None:
        """Releases the device (again: nothing)."""
        self._capture.release()


class RealSenseCamera:
    """An Intel RealSense's colour stream (the paper's wrist camera) at 30 frames/s.

    Args:
        size: Side of the square frames delivered.
        serial: The device's serial number (the first device when None).

    Raises:
        ImportError: ``pyrealsense2`` is not installed.
    """

    def __init__(self, size: int, serial: str | None = None) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as error:
            raise ImportError("the RealSense camera needs pyrealsense2: pip install 'cfpred[robot]'") from error
        self._config = rs.config()
        if serial is not None:
            self._config.enable_device(serial)
        self._config.enable_stream(rs.stream.color, 640, 480, rs.format.rgb8, 30)
        self._pipeline: Any = rs.pipeline()
        try:
            self._pipeline.start(self._config)
        except RuntimeError as error:
            raise CameraFault(f"the RealSense camera does not start: {error} (is it plugged in, on USB 3?)") from error
        self._running = True
        self._rs: Any = rs
        self.size = size
        self.frame_time: float | None = None

    def frame(self) -> np.ndarray:
        """The newest colour frame, without waiting when one arrived since the last call (the control loop
        goes on); otherwise the next one, and a stream that delivers none within :data:`FRAME_TIMEOUT_MS` is
        restarted once.

        Raises:
            CameraFault: no frame after the restart either.
        """
        frames = self._pipeline.poll_for_frames()
        if not frames:
            frames = self._wait_for_frames()
        colour = frames.get_color_frame()
        self.frame_time = self._capture_time(colour)
        return square_rgb(np.asanyarray(colour.get_data()), self.size)

    def _wait_for_frames(self) -> Any:
        try:
            return self._pipeline.wait_for_frames(FRAME_TIMEOUT_MS)
        except RuntimeError:
            self._pipeline.stop()
            self._pipeline.start(self._config)
            try:
                return self._pipeline.wait_for_frames(FRAME_TIMEOUT_MS)
            except RuntimeError as error:
                raise CameraFault(
                    f"the RealSense camera delivered no frame in {FRAME_TIMEOUT_MS} ms: {error}"
                ) from error

    def _capture_time(self, colour: Any) -> float:
        """When ``colour`` was captured, on ``time.monotonic``'s clock: librealsense's global and system
        timestamps are the host's wall clock in ms (the global one converted from the camera's own clock);
        a frame stamped only on the camera's clock gets the time it reached cfpred."""
        now = time.monotonic()
        domains = self._rs.timestamp_domain
        if colour.get_frame_timestamp_domain() in (domains.global_time, domains.system_time):
            return now - (time.time() - colour.get_timestamp() / 1000.0)
        return now

    def close(self) -> None:
        """Stops the stream, once (librealsense raises when a stopped pipeline is stopped again)."""
        if self._running:
            self._running = False
            self._pipeline.stop()
