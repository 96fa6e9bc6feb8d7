"""Loading a collected dataset as validated arrays for the GVF learner and its evaluation."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.manifest import ManifestError, check_manifest
from cfpred.task import PEG_IN_HOLE_ID, PEG_IN_HOLE_REAL_ID

DATASET_FORMAT_VERSION = 2
"""The layout of a cfpred dataset's arrays and metadata; loading refuses any other. (``cfpred_version``, the
code that collected it, is recorded for people; what decides compatibility is this and the env id.)
Version 2 added the episodes' digests."""
DATASET_FILES = ("main_data.hdf5", "metadata.json")
"""The files of a dataset's ``data`` directory (Minari's), each in the dataset's manifest."""
DIGESTS_KEY = "cfpred_episode_digests"
"""The metadata entry with each episode's SHA-256 digest (:func:`episode_digest`), checked on every load."""
ROBOT_KEY = "cfpred_robot"
"""The metadata entry of a robot dataset: the cell's robot and the taught target (JSON)."""


def episode_digest(episode: Any) -> str:
    """SHA-256 of a Minari episode's arrays (observations, actions, rewards, ends, infos), with their names,
    dtypes and shapes, in a fixed order."""
    digest = hashlib.sha256()
    parts = [
        *((f"observations/{key}", value) for key, value in sorted(episode.observations.items())),
        ("actions", episode.actions),
        ("rewards", episode.rewards),
        ("terminations", episode.terminations),
        ("truncations", episode.truncations),
        *((f"infos/{key}", value) for key, value in sorted((episode.infos or {}).items())),
    ]
    for name, value in parts:
        array = np.ascontiguousarray(np.asarray(value))
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


REQUIRED_OBSERVATIONS = ("joints", "torques", "prev_action")
ROBOT_STOP_KEYS = ("safety_stop", "robot_fault")
"""A robot dataset's infos that say whether the safety monitor or a reflex stopped the arm at an observation."""
REQUIRED_INFOS = {
    PEG_IN_HOLE_ID: ("relative_pose", "is_success", "sim_state", "behaviour_log_prob"),
    PEG_IN_HOLE_REAL_ID: ("relative_pose", "is_success", "behaviour_log_prob", *ROBOT_STOP_KEYS),
}
"""The infos a dataset of each env must hold: a robot has no simulator state to save, but its stops."""


class DatasetError(ValueError):
    """A dataset directory is missing, unreadable, or does not hold what cfpred expects."""


@dataclasses.dataclass(frozen=True)
class OfflineDataset:
    """All episodes of a dataset, concatenated.

    Observation-indexed arrays have one row per observation (each episode contributes T + 1, the reset's
    first); transition-indexed arrays have one row per step. Transition ``i`` goes from observation
    ``obs_index[i]`` to ``obs_index[i] + 1`` by ``actions[i]``.

    Attributes:
        observations: Observation arrays by key (``image`` if stored, ``joints``, ``torques``, ``prev_action``).
        infos: Info arrays by key, observation-indexed (``relative_pose``, ``is_success``, ``sim_state``
            (not in a robot's dataset), ``behaviour_log_prob``; a robot's ``safety_stop`` and ``robot_fault``).
        actions: (N, 7) float32 actions.
        rewards: (N,) rewards.
        terminated: (N,) whether the transition ends the episode by success (no bootstrap past it).
        truncated: (N,) whether the transition ends the episode by the time limit (bootstrap past it).
        obs_index: (N,) observation row of each transition's start state.
        episode_index: (N,) episode of each transition.
        episode_seeds: (E,) reset seed of each episode.
        episode_controllers: (E,) controller name of each episode.
        episode_handover_steps: (E,) the step at which a budget's ``pbvs_then_random`` episode handed over
            (its earlier actions are PBVS's, the rest the random controller's); -1 elsewhere (the
            controller drew it, or the episode has one controller).
        metadata: The dataset's metadata (collection config, env config, code version).
    """

    observations: dict[str, np.ndarray]
    infos: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    obs_index: np.ndarray
    episode_index: np.ndarray
    episode_seeds: np.ndarray
    episode_controllers: np.ndarray
    episode_handover_steps: np.ndarray
    metadata: dict[str, Any]

    @property
    def num_transitions(self) -> int:
        """Number of transitions (steps)."""
        return len(self.actions)

    @property
    def num_episodes(self) -> int:
        """Number of episodes."""
        return len(self.episode_seeds)

    @property
    def next_obs_index(self) -> np.ndarray:
        """Observation row of each transition's next state."""
        return self.obs_index + 1

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """Constructor arguments of the env that produced the data."""
        return json.loads(self.metadata["cfpred_env_kwargs"])

    def sim_states(self, purpose: str) -> np.ndarray:
        """The simulator state saved at every observation, which ``purpose`` (a phrase for the error) needs.

        Raises:
            DatasetError: the dataset was collected on a robot, which saves none.
        """
        if "sim_state" not in self.infos:
            raise DatasetError(
                f"{purpose} replays the simulator states of the dataset's observations, and this dataset was "
                f"collected on a robot ({self.metadata.get(ROBOT_KEY)}), which has none"
            )
        return self.infos["sim_state"]


def _episode_arrays(
    episode, index: int, required_infos: tuple[str, ...]
) -> tuple[dict, dict, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    steps = len(episode.actions)
    observations = episode.observations
    if not isinstance(observations, dict):
        raise DatasetError(f"episode {index}: observations must be a dict, got {type(observations).__name__}")
    missing = [key for key in REQUIRED_OBSERVATIONS if key not in observations]
    if missing:
        raise DatasetError(f"episode {index}: observations lack {missing}; present: {sorted(observations)}")
    infos = episode.infos or {}
    missing = [key for key in required_infos if key not in infos]
    if missing:
        raise DatasetError(f"episode {index}: infos lack {missing}; present: {sorted(infos)}")
    for group, arrays in (("observations", observations), ("infos", infos)):
        for key, value in arrays.items():
            if len(value) != steps + 1:
                raise DatasetError(
                    f"episode {index}: {group}/{key} has {len(value)} rows, expected {steps + 1} "
                    f"(one more than its {steps} actions)"
                )
    actions = np.asarray(episode.actions, dtype=np.float32)
    if actions.ndim != 2 or actions.shape[1] != 7:
        raise DatasetError(f"episode {index}: actions must be (T, 7), got {actions.shape}")
    if not np.all(np.isfinite(actions)) or np.any(np.abs(actions) > 1.0 + 1e-6):
        raise DatasetError(f"episode {index}: actions must be finite and inside [-1, 1]")
    for group, arrays, keys in (
        ("observations", observations, REQUIRED_OBSERVATIONS),
        ("infos", infos, tuple(key for key in ("relative_pose", "sim_state") if key in required_infos)),
    ):
        for key in keys:
            if not np.all(np.isfinite(arrays[key])):
                raise DatasetError(f"episode {index}: {group}/{key} contains non-finite values (NaN or inf)")
    rewards = np.asarray(episode.rewards)
    if not np.all(np.isfinite(rewards)):
        raise DatasetError(f"episode {index}: rewards contain non-finite values (NaN or inf)")
    return (
        observations,
        infos,
        actions,
        rewards,
        np.asarray(episode.terminations, bool),
        np.asarray(episode.truncations, bool),
    )


def _stored_episode_count(data_file: Path) -> int:
    """The number of episode groups in a Minari HDF5 file."""
    import h5py

    with h5py.File(data_file, "r") as file:
        return sum(1 for name in file if name.startswith("episode_"))


def recorded_digests(path: Path | str) -> list[str]:
    """The episodes' digests recorded in the dataset at ``path`` when it was collected, read from its metadata
    without loading its data: enough to tell whether a dataset loaded before is this one.

    Raises:
        DatasetError: the directory has no readable metadata with the digests.
    """
    metadata_file = Path(path) / "data" / "metadata.json"
    try:
        digests = json.loads(metadata_file.read_text()).get(DIGESTS_KEY)
    except (OSError, ValueError, AttributeError) as error:
        raise DatasetError(f"{metadata_file} could not be read as a dataset's metadata ({error})") from error
    if not isinstance(digests, list):
        raise DatasetError(f"{metadata_file} lacks the episodes' digests ({DIGESTS_KEY}): collect it again")
    return digests


def load_dataset(path: Path | str) -> OfflineDataset:
    """Loads and validates a dataset written by :func:`cfpred.data.collect`.

    Raises:
        DatasetError: the directory is missing, is not a readable Minari dataset (truncated or corrupt file),
            or lacks fields or shapes cfpred needs. The message says which.
    """
    path = Path(path).resolve()
    data_path = path / "data"
    if not path.is_dir():
        raise DatasetError(f"dataset directory {path} does not exist")
    if not (data_path / "main_data.hdf5").is_file() or not (data_path / "metadata.json").is_file():
        partial = path.with_name(path.name + ".partial")
        hint = (
            f" (an unfinished collection is at {partial}: rerun `cfpred collect` to resume it)"
            if partial.exists()
            else ""
        )
        raise DatasetError(f"{path} is not a cfpred dataset: expected data/main_data.hdf5 and data/metadata.json{hint}")
    try:
        check_manifest(path, "dataset", required=[f"data/{name}" for name in DATASET_FILES])
    except ManifestError as problem:
        raise DatasetError(f"{problem}: collect it again") from problem
    import minari  # a dependency of cfpred, imported here so that the command line stays light

    try:
        dataset = minari.MinariDataset(data_path)
        episodes = list(dataset.iterate_episodes())
        metadata = dict(dataset.storage.metadata)
        episode_metadata = list(dataset.storage.get_episode_metadata(range(dataset.total_episodes)))
        stored = _stored_episode_count(data_path / "main_data.hdf5")
    except Exception as error:  # h5py and minari raise many types for corrupt files
        raise DatasetError(
            f"{path} could not be read as a Minari dataset ({type(error).__name__}: {error}); "
            "the file may be truncated or corrupt: collect it again"
        ) from error
    if not episodes:
        raise DatasetError(f"{path} holds no episodes")
    if stored != len(episodes):
        raise DatasetError(
            f"{path}: its metadata count {len(episodes)} episodes (total_episodes), its data file holds {stored}; "
            "the metadata was edited or the file is damaged: collect it again"
        )
    if "cfpred_env_kwargs" not in metadata:
        raise DatasetError(f"{path} lacks cfpred metadata (cfpred_env_kwargs): not written by `cfpred collect`")
    if metadata.get("cfpred_format_version") != DATASET_FORMAT_VERSION:
        raise DatasetError(
            f"{path} has dataset format version {metadata.get('cfpred_format_version')!r}; this cfpred reads "
            f"version {DATASET_FORMAT_VERSION}: collect it again"
        )
    env_id = metadata.get("cfpred_env_id")
    if env_id not in REQUIRED_INFOS:
        raise DatasetError(
            f"{path} was collected in {env_id!r}, whose dynamics differ from this cfpred's {PEG_IN_HOLE_ID!r} "
            f"(the version history is in PegInHoleEnv's docstring) and which is not the robot's "
            f"{PEG_IN_HOLE_REAL_ID!r}: collect it again"
        )
    required_infos = REQUIRED_INFOS[env_id]

    digests = metadata.get(DIGESTS_KEY)
    if not isinstance(digests, list) or len(digests) != len(episodes):
        raise DatasetError(
            f"{path} lacks the digests of its {len(episodes)} episodes ({DIGESTS_KEY}); collect it again"
        )
    damaged = [index for index, episode in enumerate(episodes) if episode_digest(episode) != digests[index]]
    if damaged:
        raise DatasetError(
            f"{path}: episodes {damaged} do not match the digests recorded at collection: the data file is "
            "damaged; collect it again"
        )
    parts = [_episode_arrays(episode, index, required_infos) for index, episode in enumerate(episodes)]
    keys = set(parts[0][0])
    for index, part in enumerate(parts):
        if set(part[0]) != keys:
            raise DatasetError(f"episode {index}: observation keys {sorted(part[0])} differ from {sorted(keys)}")
    observations = {key: np.concatenate([p[0][key] for p in parts]) for key in keys}
    infos = {key: np.concatenate([np.asarray(p[1][key]) for p in parts]) for key in required_infos}
    lengths = np.array([len(p[2]) for p in parts])
    starts = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])
    obs_index = np.concatenate([start + np.arange(length) for start, length in zip(starts, lengths)])
    return OfflineDataset(
        observations=observations,
        infos=infos,
        actions=np.concatenate([p[2] for p in parts]),
        rewards=np.concatenate([p[3] for p in parts]),
        terminated=np.concatenate([p[4] for p in parts]),
        truncated=np.concatenate([p[5] for p in parts]),
        obs_index=obs_index,
        episode_index=np.repeat(np.arange(len(parts)), lengths),
        episode_seeds=np.array([m.get("seed", -1) for m in episode_metadata]),
        episode_controllers=np.array([m.get("controller", "unknown") for m in episode_metadata]),
        episode_handover_steps=np.array([m.get("handover_step", -1) for m in episode_metadata], dtype=np.int64),
        metadata=metadata,
    )
