"""The operator's live view of a robot run: the wrist camera's newest image and what the env reports of the
step, on a local web page.

HIL-SERL shows its cameras in a window on the robot's PC; a page needs no display there, and reaches the
operator's laptop through ``ssh -L PORT:127.0.0.1:PORT``. It listens on the loopback address only: the page
shows the cell, and nothing on it can move the arm. :class:`LiveViewWrapper` puts every observation of the
real robot's env on it, training and evaluation episodes alike.
"""

from __future__ import annotations

import logging
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import gymnasium as gym
import numpy as np

logger = logging.getLogger(__name__)

LIVE_VIEW_HOST = "127.0.0.1"
"""Where the page listens: this machine only."""
REFRESH_MS = 100
"""How often the page fetches the newest image (ms): three control periods."""
ZOOM = 4
"""Each image pixel as ZOOM x ZOOM screen pixels (an 84 x 84 frame shown at 336 x 336)."""

PAGE = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>cfpred live view</title></head>
<body style="font-family: monospace">
<img id="frame" alt="waiting for the first frame" style="image-rendering: pixelated">
<pre id="caption"></pre>
<script>
setInterval(() => {{
  document.getElementById("frame").src = "/frame.png?" + Date.now();
  fetch("/caption").then(r => r.text()).then(t => document.getElementById("caption").textContent = t);
}}, {REFRESH_MS});
</script>
</body></html>
"""


def png_bytes(image: np.ndarray, zoom: int = ZOOM) -> bytes:
    """An (H, W, 3) uint8 RGB image as PNG, each pixel repeated ``zoom`` times along both axes.

    Raises:
        ValueError: the image is not (H, W, 3) uint8.
    """
    import imageio.v3 as iio

    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"the live view shows (H, W, 3) uint8 images, got {image.shape} {image.dtype}")
    return bytes(iio.imwrite("<bytes>", image.repeat(zoom, axis=0).repeat(zoom, axis=1), extension=".png"))


class LiveView:
    """A page at ``http://127.0.0.1:PORT/`` that shows the newest image given to :meth:`show` and its caption,
    served from a thread of its own until :meth:`close`.

    Args:
        port: The port to listen on; 0 takes a free one (:attr:`url` says which).

    Raises:
        ValueError: the port cannot be listened on (another program holds it).
    """

    def __init__(self, port: int = 0) -> None:
        self._lock = threading.Lock()
        self._image: np.ndarray | None = None
        self._png: bytes | None = None
        self._caption = "waiting for the first frame"
        view = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                path = self.path.split("?")[0]
                if path == "/":
                    self._send(200, "text/html; charset=utf-8", PAGE.encode())
                elif path == "/frame.png":
                    png, _ = view.latest()
                    if png is None:
                        self._send(204, "text/plain", b"")  # no frame yet
                    else:
                        self._send(200, "image/png", png)
                elif path == "/caption":
                    self._send(200, "text/plain; charset=utf-8", view.latest()[1].encode())
                else:
                    self._send(404, "text/plain", b"not found")

            def _send(self, status: int, kind: str, body: bytes) -> None:
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: Any) -> None:
                """Silent: a request every 100 ms would fill the run's log."""

        try:
            self._server = ThreadingHTTPServer((LIVE_VIEW_HOST, port), Handler)
        except OSError as error:
            raise ValueError(
                f"the live view cannot listen on {LIVE_VIEW_HOST}:{port}: {error.strerror or error} "
                "(another program holds the port: choose another, or 0 for a free one)"
            ) from error
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="cfpred-live-view", daemon=True)
        self._thread.start()
        self._closed = False
        logger.info("live view: %s (from another machine: ssh -L %d:127.0.0.1:%d)", self.url, self.port, self.port)

    @property
    def port(self) -> int:
        """The port the page is served on."""
        return int(self._server.server_address[1])

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{LIVE_VIEW_HOST}:{self.port}/"

    def show(self, image: np.ndarray, caption: str) -> None:
        """Makes ``image`` (H, W, 3 uint8) and ``caption`` what the page shows next. Only a copy is kept: the
        PNG is encoded when the page asks for it (every 100 ms, in the server's thread), not in the env's step.
        """
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"the live view shows (H, W, 3) uint8 images, got {image.shape} {image.dtype}")
        with self._lock:
            self._image, self._png, self._caption = image.copy(), None, caption

    def latest(self) -> tuple[bytes | None, str]:
        """The PNG and the caption the page shows now (no PNG before the first :meth:`show`); the PNG of one
        image is encoded once."""
        with self._lock:
            if self._png is None and self._image is not None:
                self._png = png_bytes(self._image)
            return self._png, self._caption

    def close(self) -> None:
        """Stops serving and frees the port (again: nothing)."""
        if not self._closed:
            self._closed = True
            self._server.shutdown()
            self._server.server_close()
            self._thread.join()


class LiveViewWrapper(gym.Wrapper):
    """Puts each observation of the real robot's env on a :class:`LiveView`: the wrist image, with the
    episode, its step, the external torques and, when the step ended the episode, what ended it.

    Args:
        env: The real robot's env (``PegInHoleRealEnv``: dict observations with ``image`` and ``torques``).
        view: The page (closed with the env).
    """

    def __init__(self, env: gym.Env, view: LiveView) -> None:
        super().__init__(env)
        self.view = view
        self.episode = 0
        self.step_in_episode = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Resets the env and shows its first observation."""
        observation, info = self.env.reset(**kwargs)
        self.episode += 1
        self.step_in_episode = 0
        self._show(observation, info)
        return observation, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Steps the env and shows the observation."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.step_in_episode += 1
        self._show(observation, info)
        return observation, reward, terminated, truncated, info

    def _show(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        torques = " ".join(f"{t:+.1f}" for t in observation["torques"])
        lines = [f"episode {self.episode}, step {self.step_in_episode}", f"external torques (Nm): {torques}"]
        if info.get("ended_by"):
            lines.append(f"ended by: {info['ended_by']}")
        if info.get("frame_age_ms") is not None:
            lines.append(f"image {info['frame_age_ms']:.0f} ms older than the state")
        self.view.show(observation["image"], "\n".join(lines))

    def close(self) -> None:
        """Closes the env, then the page."""
        try:
            super().close()
        finally:
            self.view.close()
