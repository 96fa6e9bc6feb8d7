"""Running a controller in the peg-in-hole env for seeded episodes, with optional video."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cfpred.controllers import Controller
from cfpred.episodes import run_episode
from cfpred.video import check_video_path, rendered_frame, side_by_side, write_video


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode.

    Attributes:
        seed: Seed given to ``env.reset`` (and the controller).
        success: Whether the episode ended in success.
        steps: Number of env steps taken.
        episode_return: Sum of rewards.
    """

    seed: int
    success: bool
    steps: int
    episode_return: float


@dataclasses.dataclass(frozen=True)
class RolloutSummary:
    """Aggregate of several episodes (what ``cfpred rollout --json`` prints)."""

    episodes: int
    success_rate: float
    mean_steps: float
    mean_return: float
    results: tuple[EpisodeResult, ...]

    @classmethod
    def of(cls, results: list[EpisodeResult]) -> RolloutSummary:
        """Summarises episode results."""
        return cls(
            episodes=len(results),
            success_rate=float(np.mean([r.success for r in results])),
            mean_steps=float(np.mean([r.steps for r in results])),
            mean_return=float(np.mean([r.episode_return for r in results])),
            results=tuple(results),
        )

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable dict."""
        return dataclasses.asdict(self)


def run_controller_episode(
    env: gym.Env,
    controller: Controller,
    seed: int,
    on_observation: Callable[[dict[str, np.ndarray]], None] | None = None,
) -> EpisodeResult:
    """Runs one episode of ``controller`` (reset with the env's seed) until termination or truncation;
    ``on_observation`` sees every observation, the first one included."""
    controller.reset(seed=seed)

    def observe(observation: dict[str, np.ndarray], _: dict[str, Any]) -> None:
        if on_observation is not None:
            on_observation(observation)

    episode = run_episode(
        env,
        lambda observation, info: controller.act(observation, info)[0],
        seed,
        on_reset=observe,
        on_step=lambda step: observe(step.next_observation, step.info),
    )
    return EpisodeResult(seed, episode.success, episode.steps, episode.episode_return)


def run_episodes(
    env: gym.Env,
    controller: Controller,
    episodes: int,
    seed: int = 0,
    video_path: Path | None = None,
    video_episodes: int = 3,
) -> RolloutSummary:
    """Runs ``episodes`` episodes with seeds ``seed, seed + 1, ...``; records the first few to a video.

    The env must observe images and have ``render_mode="rgb_array"`` when ``video_path`` is given.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    frames: list[np.ndarray] = []
    if video_path is not None:
        check_video_path(video_path)
        if env.render_mode != "rgb_array":
            raise ValueError("recording a video needs an env made with render_mode='rgb_array'")

    def record(observation: dict[str, np.ndarray]) -> None:
        frames.append(side_by_side(observation["image"], rendered_frame(env)))

    results = []
    for index in range(episodes):
        recording = video_path is not None and index < video_episodes
        results.append(run_controller_episode(env, controller, seed + index, record if recording else None))
    if video_path is not None:
        write_video(video_path, frames, fps=env.metadata.get("render_fps", 30))
    return RolloutSummary.of(results)
