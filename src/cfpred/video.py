"""Writing rollout videos: the eye-in-hand view beside the third-person view."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from cfpred.files import atomic_path

if TYPE_CHECKING:
    import gymnasium as gym

VIDEO_SUFFIXES = (".gif", ".mp4")


def side_by_side(eye_in_hand: np.ndarray, third_person: np.ndarray) -> np.ndarray:
    """One frame: the eye-in-hand image resized (nearest neighbour) to the third-person frame's height, left."""
    height = third_person.shape[0]
    width = round(eye_in_hand.shape[1] * height / eye_in_hand.shape[0])
    rows = np.arange(height) * eye_in_hand.shape[0] // height
    columns = np.arange(width) * eye_in_hand.shape[1] // width
    return np.concatenate([eye_in_hand[rows][:, columns], third_person], axis=1)


def check_video_path(path: Path) -> None:
    """Raises ``ValueError`` for an unsupported suffix, ``ImportError`` if MP4 support is missing."""
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"video path must end in one of {VIDEO_SUFFIXES}, got {str(path)!r}")
    if path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as error:
            raise ImportError("writing MP4 needs imageio-ffmpeg: pip install 'cfpred[video]'") from error


def rendered_frame(env: gym.Env) -> np.ndarray:
    """The env's rendered frame (H, W, 3).

    Raises:
        TypeError: the env renders no RGB array (it was made without ``render_mode="rgb_array"``).
    """
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise TypeError(
            f"the env renders {type(frame).__name__}, not an RGB array: make it with render_mode='rgb_array'"
        )
    return frame


def write_video(path: Path, frames: list[np.ndarray], fps: int = 30) -> None:
    """Writes frames as GIF or MP4 (by suffix), through a temporary file renamed into place."""
    import imageio.v2 as imageio

    check_video_path(path)
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    images: list[npt.ArrayLike] = list(frames)
    with atomic_path(path) as temporary:
        if path.suffix.lower() == ".gif":
            imageio.mimsave(temporary, images, duration=1000 / fps, loop=0)
        else:
            imageio.mimsave(temporary, images, fps=fps)
