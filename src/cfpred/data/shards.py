"""One collection episode: where it runs, its run into flat arrays, and its shard file.

A shard (``OUT.partial/shards/episode_NNNNN.npz``) holds one episode whole, written through a temporary
file and a rename; :mod:`cfpred.data.collection` assembles the shards into the dataset and
:mod:`cfpred.data.ahead`'s helpers write the episodes they collect ahead the same way.
"""

from __future__ import annotations

import dataclasses
import logging
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cfpred.controllers.base import Controller
from cfpred.data.config import CollectionConfig
from cfpred.data.dataset import ROBOT_STOP_KEYS
from cfpred.envs import PEG_IN_HOLE_ID
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.episodes import Step, run_episode
from cfpred.files import atomic_path

if TYPE_CHECKING:
    import gymnasium as gym

logger = logging.getLogger(__name__)

INFO_KEYS = ("relative_pose", "is_success", "sim_state", "behaviour_log_prob")


@dataclasses.dataclass(frozen=True)
class EpisodeSource:
    """Where a collection's episodes run, and what its dataset records of that.

    Attributes:
        env: The env the controllers drive (the simulator's, or the real robot's on a cell).
        env_id: The env's id, stored as the dataset's ``cfpred_env_id``.
        sim_state: The simulator's state now, saved after the reset and each step; None on a robot.
        robot: What the dataset stores as ``cfpred_robot`` (the cell and the taught target); None in the
            simulator.
        prepare: Called with each episode's seed before it starts (a robot cell's grasp for it); None: nothing
            to prepare.
    """

    env: gym.Env
    env_id: str
    sim_state: Callable[[], np.ndarray] | None = None
    robot: dict[str, Any] | None = None
    prepare: Callable[[int], None] | None = None

    @property
    def info_keys(self) -> tuple[str, ...]:
        """The infos its episodes store: a robot's have no ``sim_state`` but say where the arm was stopped."""
        if self.sim_state is not None:
            return INFO_KEYS
        return (*(key for key in INFO_KEYS if key != "sim_state"), *ROBOT_STOP_KEYS)


def run_collection_episode(
    source: EpisodeSource, controller: Controller, seed: int, max_steps: int
) -> dict[str, np.ndarray]:
    """One episode as flat arrays: ``observations/KEY`` and ``infos/KEY`` (T + 1 rows), the rest T rows.

    The last step is truncated (bootstrapped past) when the step limit, a safety stop or a robot fault
    ended the episode, and terminated on success.
    """
    env, sim_state = source.env, source.sim_state
    if source.prepare is not None:
        source.prepare(seed)
    controller.reset(seed=seed)
    observations: list[dict[str, np.ndarray]] = []
    infos: list[dict[str, Any]] = []
    log_probs: list[float] = []
    actions, rewards, terminations, truncations = [], [], [], []

    def act(observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        action, log_prob = controller.act(observation, info)
        log_probs.append(log_prob)
        return action

    def record(info: dict[str, Any], log_prob: float) -> None:
        stops = {key: info[key] is not None for key in ROBOT_STOP_KEYS if key in info}  # a reason, or None
        infos.append(
            {
                **info,
                **stops,
                "behaviour_log_prob": log_prob,
                **({} if sim_state is None else {"sim_state": sim_state()}),
            }
        )

    def on_reset(observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        observations.append(observation)
        record(info, np.nan)

    def on_step(step: Step) -> None:
        observations.append(step.next_observation)
        record(step.info, log_probs[-1])
        actions.append(step.action)
        rewards.append(step.reward)
        terminations.append(step.terminated)
        truncations.append(not step.terminated and (step.truncated or step.index == max_steps - 1))

    run_episode(env, act, seed, on_reset=on_reset, on_step=on_step, max_steps=max_steps)
    episode = {f"observations/{key}": np.stack([o[key] for o in observations]) for key in observations[0]}
    episode.update({f"infos/{key}": np.stack([np.asarray(i[key]) for i in infos]) for key in source.info_keys})
    episode["infos/is_success"] = episode["infos/is_success"].astype(bool)
    episode["infos/behaviour_log_prob"] = episode["infos/behaviour_log_prob"].astype(np.float64)
    episode["actions"] = np.stack(actions).astype(np.float32)
    episode["rewards"] = np.asarray(rewards, dtype=np.float64)
    episode["terminations"] = np.asarray(terminations, dtype=bool)
    episode["truncations"] = np.asarray(truncations, dtype=bool)
    return episode


def shard_path(shards: Path, index: int) -> Path:
    return shards / f"episode_{index:05d}.npz"


def write_shard(path: Path, episode: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as temporary, open(temporary, "wb") as file:
        np.savez(file, allow_pickle=False, **episode)


def read_shard(path: Path) -> dict[str, np.ndarray] | None:
    """Every array of the shard at ``path``, or None when there is none or it is damaged (then it is removed,
    with a line on stderr naming it: episodes are seeded by their index, so collecting it again gives the
    same episode)."""
    if not path.exists():
        return None
    try:
        with np.load(path) as shard:
            return {key: shard[key] for key in shard.files}  # reading every array checks its CRC
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as problem:
        logger.warning("%s is damaged (%s: %s): collecting its episode again", path, type(problem).__name__, problem)
        path.unlink()
        return None


def simulator_source(config: CollectionConfig) -> EpisodeSource:
    """The simulator's env of ``config``, saving its state at every step."""
    env = PegInHoleEnv(**config.env_kwargs())
    return EpisodeSource(env, PEG_IN_HOLE_ID, sim_state=env.get_state)
