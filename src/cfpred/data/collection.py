"""``cfpred collect``: offline runs with the PBVS and random controllers into a Minari dataset.

An episode is driven by PBVS, by the random controller, or (``handover_fraction``) by PBVS handing over to
the random controller after a random number of steps; the episode's metadata name its controller.

Each episode is first written on its own to ``OUT.partial/shards/episode_NNNNN.npz`` (through a temporary
file and a rename, so a shard on disk is always complete). An interrupted collection started again with
the same arguments skips the shards it finds. When every episode is there the shards are assembled into a
Minari dataset (``OUT.partial/dataset``), which is renamed to ``OUT`` in one step: ``OUT`` either does not
exist or holds a complete dataset.

Per step the dataset holds the observation dict (image, joints, torques, prev_action), action, reward,
terminated, truncated, and infos (``relative_pose``, ``is_success``, ``sim_state`` and
``behaviour_log_prob``). Infos have one entry more than actions (the reset's first), like observations;
``behaviour_log_prob[t + 1]`` is the log-density of ``actions[t]`` under the controller that chose it (NaN
at reset). It is for evaluation only: the GVF learner treats the behaviour policy as unknown.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

import cfpred
from cfpred.controllers import HandoverController, PBVSController, RandomController
from cfpred.controllers.base import Controller
from cfpred.data.config import CollectionConfig
from cfpred.envs import PEG_IN_HOLE_ID
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.files import atomic_path, directory_lock

DATASET_FORMAT_VERSION = 1
INFO_KEYS = ("relative_pose", "is_success", "sim_state", "behaviour_log_prob")


def _code_version() -> str:
    """cfpred's version, with the git commit when run from a checkout."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
            check=True,
        ).stdout.strip()
        return f"{cfpred.__version__}+g{commit}"
    except (OSError, subprocess.SubprocessError):
        return cfpred.__version__


def _make_controller(name: str, config: CollectionConfig) -> Controller:
    """The controller of an episode named ``name`` by :meth:`CollectionConfig.controller_names`."""
    if name == "pbvs":
        return PBVSController(noise_std=config.pbvs_noise_std)
    random = RandomController(
        redraw_probability=config.random_redraw_probability,
        perturbation_std=config.random_perturbation_std,
        max_action=config.random_max_action,
    )
    if name == "pbvs_then_random":
        return HandoverController(PBVSController(noise_std=config.pbvs_noise_std), random, config.handover_steps)
    return random


def run_collection_episode(
    env: PegInHoleEnv, controller: Controller, seed: int, max_steps: int
) -> dict[str, np.ndarray]:
    """One episode as flat arrays: ``observations/KEY`` and ``infos/KEY`` (T + 1 rows), the rest T rows."""
    observation, info = env.reset(seed=seed)
    controller.reset(seed=seed)
    observations = [observation]
    infos = [{**info, "sim_state": env.get_state(), "behaviour_log_prob": np.nan}]
    actions, rewards, terminations, truncations = [], [], [], []
    for step in range(max_steps):
        action, log_prob = controller.act(observation, info)
        observation, reward, terminated, _, info = env.step(action)
        truncated = not terminated and step == max_steps - 1
        observations.append(observation)
        infos.append({**info, "sim_state": env.get_state(), "behaviour_log_prob": log_prob})
        actions.append(action)
        rewards.append(reward)
        terminations.append(terminated)
        truncations.append(truncated)
        if terminated:
            break
    episode = {f"observations/{key}": np.stack([o[key] for o in observations]) for key in observations[0]}
    episode.update({f"infos/{key}": np.stack([np.asarray(i[key]) for i in infos]) for key in INFO_KEYS})
    episode["infos/is_success"] = episode["infos/is_success"].astype(bool)
    episode["infos/behaviour_log_prob"] = episode["infos/behaviour_log_prob"].astype(np.float64)
    episode["actions"] = np.stack(actions).astype(np.float32)
    episode["rewards"] = np.asarray(rewards, dtype=np.float64)
    episode["terminations"] = np.asarray(terminations, dtype=bool)
    episode["truncations"] = np.asarray(truncations, dtype=bool)
    return episode


def _shard_path(shards: Path, index: int) -> Path:
    return shards / f"episode_{index:05d}.npz"


def _write_shard(path: Path, episode: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as temporary, open(temporary, "wb") as file:
        np.savez(file, allow_pickle=False, **episode)


def _assemble(shards: Path, destination: Path, config: CollectionConfig, env: PegInHoleEnv) -> None:
    """Writes all shards into one Minari dataset at ``destination``."""
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    if destination.exists():
        shutil.rmtree(destination)  # an assembly interrupted earlier: start it again
    destination.mkdir(parents=True)
    import gymnasium as gym
    import minari

    env_spec = dataclasses.replace(gym.spec(PEG_IN_HOLE_ID), kwargs=config.env_kwargs())
    # Images are stored raw: JPEG would make offline images differ from the ones the env gives online.
    storage = MinariStorage.new(
        destination / "data",
        observation_space=env.observation_space,
        action_space=env.action_space,
        env_spec=env_spec,
        jpeg_encoding=False,
    )
    names = config.controller_names()
    for index in range(config.runs):
        with np.load(_shard_path(shards, index)) as shard:
            episode = {key: shard[key] for key in shard.files}
        buffer = EpisodeBuffer(
            id=index,
            seed=config.seed + index,
            observations={k.split("/", 1)[1]: v for k, v in episode.items() if k.startswith("observations/")},
            actions=episode["actions"],
            rewards=episode["rewards"].tolist(),
            terminations=episode["terminations"].tolist(),
            truncations=episode["truncations"].tolist(),
            infos={k.split("/", 1)[1]: v for k, v in episode.items() if k.startswith("infos/")},
        )
        storage.update_episodes([buffer])
    storage.update_episode_metadata([{"controller": name} for name in names], episode_indices=range(config.runs))
    storage.update_metadata(
        {
            "dataset_id": "cfpred/peg-in-hole-offline-v0",
            "minari_version": minari.__version__,
            "cfpred_format_version": DATASET_FORMAT_VERSION,
            "cfpred_version": _code_version(),
            "cfpred_collection_config": json.dumps(dataclasses.asdict(config)),
            "cfpred_env_id": PEG_IN_HOLE_ID,
            "cfpred_env_kwargs": json.dumps(config.env_kwargs()),
            "cfpred_state_size": env.state_size,
        }
    )


def collect(out: Path, config: CollectionConfig = CollectionConfig(), progress: bool = True) -> Path:
    """Collects the dataset into ``out`` (resuming an interrupted run); returns ``out``.

    Raises:
        FileExistsError: ``out`` already holds something.
        ValueError: a partial collection at ``out.partial`` was started with a different configuration.
        DirectoryLockedError: another process is collecting into ``out``.
    """
    out = Path(out).resolve()  # Minari resolves relative paths against its own root
    with directory_lock(out):
        return _collect(out, config, progress)


def _collect(out: Path, config: CollectionConfig, progress: bool) -> Path:
    """:func:`collect` under its lock."""
    from tqdm import tqdm

    if out.exists():
        raise FileExistsError(f"{out} already exists; choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    shards = partial / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    config_file = partial / "collection_config.json"
    config_json = json.dumps(dataclasses.asdict(config), sort_keys=True)
    if config_file.exists() and config_file.read_text() != config_json:
        raise ValueError(
            f"{partial} holds a collection started with another configuration "
            f"({config_file.read_text()}); use the same arguments or remove {partial}"
        )
    config_file.write_text(config_json)

    env = PegInHoleEnv(**config.env_kwargs())
    try:
        names = config.controller_names()
        todo = [i for i in range(config.runs) if not _shard_path(shards, i).exists()]
        bar = tqdm(total=config.runs, initial=config.runs - len(todo), desc="collect", unit="run", disable=not progress)
        for index in todo:
            controller = _make_controller(names[index], config)
            episode = run_collection_episode(env, controller, config.seed + index, config.max_steps)
            _write_shard(_shard_path(shards, index), episode)
            bar.update(1)
        bar.close()
        _assemble(shards, partial / "dataset", config, env)
    finally:
        env.close()
    os.replace(partial / "dataset", out)
    shutil.rmtree(partial)
    return out
