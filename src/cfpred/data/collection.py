"""``cfpred collect``: offline runs with the PBVS and random controllers into a Minari dataset.

An episode is driven by PBVS, by the random controller, or (``handover_fraction``) by PBVS handing over to
the random controller after a random number of steps; the episode's metadata name its controller.

Each episode is first written on its own to ``OUT.partial/shards/episode_NNNNN.npz`` (through a temporary
file and a rename, so a shard on disk is always complete). An interrupted collection started again with
the same arguments skips the shards it finds (with ``workers``, helper processes collect episodes ahead on
the other cores: :mod:`cfpred.data.ahead`). When every episode is there the shards are assembled into a
Minari dataset (``OUT.partial/dataset``), which is renamed to ``OUT`` in one step: ``OUT`` either does not
exist or holds a complete dataset.

Per step the dataset holds the observation dict (image, joints, torques, prev_action), action, reward,
terminated, truncated, and infos (``relative_pose``, ``is_success``, ``sim_state`` and
``behaviour_log_prob``). Infos have one entry more than actions (the reset's first), like observations;
``behaviour_log_prob[t + 1]`` is the log-density of ``actions[t]`` under the controller that chose it (NaN
at reset). It is for evaluation only: the GVF learner treats the behaviour policy as unknown.

:func:`collect_on_robot` runs the same collection on a robot cell (:mod:`cfpred.robot.cells`) through the
real robot's env: ``relative_pose`` is the taught target seen from the end-effector, ``is_success`` the
kinematic label (:class:`~cfpred.robot.success.KinematicSuccess`), and there is no ``sim_state`` (a robot
has no simulator state to save), so the evaluations that replay simulator states refuse such a dataset. An
episode that the safety monitor or a reflex stops is truncated there, and its infos ``safety_stop`` and
``robot_fault`` (booleans, robot datasets only) say at which step and by which.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import cfpred
from cfpred.data.ahead import EpisodesAhead
from cfpred.data.config import CollectionConfig
from cfpred.data.dataset import (
    DATASET_FILES,
    DATASET_FORMAT_VERSION,
    DIGESTS_KEY,
    ROBOT_KEY,
    episode_digest,
)
from cfpred.data.plan import PlannedEpisode, episode_plan
from cfpred.data.shards import (
    EpisodeSource,
    read_shard,
    run_collection_episode,
    shard_path,
    simulator_source,
    write_shard,
)
from cfpred.envs import PEG_IN_HOLE_ID
from cfpred.files import directory_lock
from cfpred.manifest import claim_output, write_manifest
from cfpred.robot.cells import check_slot_shift, slot_displacement
from cfpred.robot.success import LABEL_DEPTH
from cfpred.seeding import stream_seed
from cfpred.task import PEG_IN_HOLE_REAL_ID, SUCCESS_DEPTH

if TYPE_CHECKING:
    from cfpred.robot.cells import RobotCell
    from cfpred.robot.safety import SafetyLimits
    from cfpred.robot.target import TaughtTarget

DRAWN_GRASPS_KEY = "drawn_grasps"
"""The robot description's key of a collection whose runs drew their grasps, and the name of those draws'
seed stream (:func:`collect_on_robot`)."""
SLOT_SHIFT_KEY = "slot_shift"
"""The robot description's key of the radius by which a collection's runs moved the slot, and the name of
those displacements' seed stream (:func:`collect_on_robot`)."""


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


def check_fits_in_memory(config: CollectionConfig) -> None:
    """Refuses a collection whose dataset could not be loaded on this machine, before any episode runs.

    Raises:
        ValueError: its upper bound of bytes (:meth:`CollectionConfig.max_bytes`) is over the physical memory.
    """
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    needed = config.max_bytes()
    if needed > memory:
        option = "--transitions-per-controller" if config.by_transitions else "--runs"
        raise ValueError(
            f"{option} asks for up to {config.max_transitions():,} transitions, about {needed / 2**30:,.1f} GiB "
            f"once loaded, more than this machine's {memory / 2**30:.1f} GiB: choose a smaller {option}"
        )


def _assemble(
    shards: Path, destination: Path, config: CollectionConfig, source: EpisodeSource, plan: list[PlannedEpisode]
) -> None:
    """Writes the shards of the episodes of ``plan`` into one Minari dataset at ``destination``.

    The one place that calls Minari below its public API (``MinariStorage.new``, ``EpisodeBuffer`` and the
    storage's ``update_*`` methods), because the public ``minari.create_dataset_from_buffers`` writes only
    under ``MINARI_DATASETS_PATH`` and takes every episode in memory at once (a 40k-transition image dataset
    is about 1 GB), where this writes into the run's own directory one shard at a time.
    ``tests/data/test_minari_contract.py`` fails when Minari changes these calls.
    """
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    if destination.exists():
        shutil.rmtree(destination)  # an assembly interrupted earlier: start it again
    destination.mkdir(parents=True)
    import gymnasium as gym
    import minari

    simulated = source.env_id == PEG_IN_HOLE_ID  # only the simulator's env is registered with Gymnasium
    env_spec = dataclasses.replace(gym.spec(PEG_IN_HOLE_ID), kwargs=config.env_kwargs()) if simulated else None
    # Images are stored raw: JPEG would make offline images differ from the ones the env gives online.
    storage = MinariStorage.new(
        destination / "data",
        observation_space=source.env.observation_space,
        action_space=source.env.action_space,
        env_spec=env_spec,
        jpeg_encoding=False,
    )
    for index in range(len(plan)):
        episode = read_shard(shard_path(shards, index))
        if episode is None:  # damaged since it was checked: the next run collects it again
            raise RuntimeError(f"{shard_path(shards, index)} was damaged while the dataset was assembled: run again")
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
    metadata = [
        {
            "controller": planned.controller,
            **({} if planned.handover_step is None else {"handover_step": planned.handover_step}),
        }
        for planned in plan
    ]
    storage.update_episode_metadata(metadata, episode_indices=range(len(plan)))
    storage.update_metadata(
        {
            "dataset_id": "cfpred/peg-in-hole-offline-v0",
            "minari_version": minari.__version__,
            "cfpred_format_version": DATASET_FORMAT_VERSION,
            "cfpred_version": _code_version(),
            "cfpred_collection_config": config.stored_json(),
            "cfpred_env_id": source.env_id,
            "cfpred_env_kwargs": json.dumps(config.env_kwargs()),
            **({} if source.sim_state is None else {"cfpred_state_size": len(source.sim_state())}),
            **({} if source.robot is None else {ROBOT_KEY: json.dumps(source.robot, sort_keys=True)}),
        }
    )
    # Digests of the arrays as they read back from the file, so that loading can tell a damaged file.
    written = minari.MinariDataset(destination / "data")
    storage.update_metadata({DIGESTS_KEY: [episode_digest(episode) for episode in written.iterate_episodes()]})
    write_manifest(destination, "dataset", [f"data/{name}" for name in DATASET_FILES])


def _holds_collection(out: Path, config: CollectionConfig, source: EpisodeSource) -> bool:
    """Whether ``out`` holds an intact dataset that ``config`` collected from ``source``: the same command's
    finished work."""
    from cfpred.data.dataset import DatasetError, load_dataset

    try:
        metadata = load_dataset(out).metadata
    except DatasetError:
        return False
    stored = metadata.get("cfpred_collection_config")
    robot = None if source.robot is None else json.dumps(source.robot, sort_keys=True)
    same_source = metadata.get("cfpred_env_id") == source.env_id and metadata.get(ROBOT_KEY) == robot
    return stored is not None and same_source and not config.differences_from(stored)


def collect(out: Path, config: CollectionConfig = CollectionConfig(), progress: bool = True, workers: int = 1) -> Path:
    """Collects the dataset into ``out`` (resuming an interrupted run) in ``workers`` processes; returns ``out``.

    A dataset that ``config`` already collected into ``out`` is kept as it is (a run killed between putting
    its dataset in place and exiting is finished), so running one command again never loses work. With
    ``workers`` above 1, helper processes collect episodes ahead (:mod:`cfpred.data.ahead`): the same
    dataset, sooner, on as many cores.

    Raises:
        FileExistsError: ``out`` already holds something else (another configuration's dataset, say).
        ValueError: a partial collection at ``out.partial`` was started with a different configuration.
        DirectoryLockedError: another process is collecting into ``out``.
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    return _collect_locked(out, config, progress, lambda: simulator_source(config), close_env=True, workers=workers)


def collect_on_robot(
    out: Path,
    config: CollectionConfig,
    cell: RobotCell,
    target: TaughtTarget,
    safety: SafetyLimits | None = None,
    progress: bool = True,
    label_depth: float = LABEL_DEPTH,
    drawn_grasps: bool = False,
    slot_shift: float = 0.0,
) -> Path:
    """:func:`collect` on a robot cell, through the real robot's env with ``target``, the safety limits
    ``safety`` (:class:`~cfpred.robot.safety.SafetyLimits`' defaults when None) and kinematic success labels
    (the module docstring) at ``label_depth`` beyond the target (m; :data:`~cfpred.robot.success.LABEL_DEPTH`);
    resumes as :func:`collect` does. The cell is left open, the peg in the taught grasp. A simulated
    workcell's torque noise, when it has one, a label depth other than ``SUCCESS_DEPTH`` and drawn grasps are
    part of the dataset's robot description (so of its identity; :func:`~cfpred.robot.success.recorded_label_depth`
    reads the depth back, :func:`drawn_grasps_of` the grasps).

    With ``drawn_grasps``, each run's peg is re-grasped first (``cell.regrasp``, from the run's seed: the
    online stage's ranges after its grasp switch) and the env's target and kinematic labels follow that grasp
    (``cell.grasp_target``), so that the pose cumulant, PBVS and the labels are the peg's at every grasp, and
    the images show the grasps the policy will meet; the default keeps the taught grasp, the paper's.

    With ``slot_shift`` (m), each run's slot is first moved by a displacement drawn uniformly over the disc of
    that radius (``cell.move_slot``, from the run's seed), and the target moves with it
    (:meth:`~cfpred.robot.target.TaughtTarget.moved_by`: on a real cell the slot goes to known places, as on a
    fixture plate), so that the cumulant is not a function of the joints alone and the GVF must find the slot
    in the image; the slot is put back after. 0, the paper's, keeps it where the target was taught.

    Raises:
        ValueError: ``config`` randomises the slot (a cell's slot moves by ``slot_shift``, not by the
            simulator's draw: ``randomize_slot=False``), ``slot_shift`` is not a radius in [0,
            :data:`~cfpred.robot.cells.MAX_SLOT_SHIFT`], or a partial collection was started with another
            configuration.
        FileExistsError, DirectoryLockedError: as for :func:`collect`.
    """
    from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
    from cfpred.robot.safety import SafetyLimits
    from cfpred.robot.success import KinematicSuccess

    if config.randomize_slot:
        raise ValueError(
            "on a robot the slot moves by slot_shift, not by the simulator's draw: collect with randomize_slot=False"
        )
    check_slot_shift(slot_shift)
    limits = SafetyLimits() if safety is None else safety

    def robot_source() -> EpisodeSource:
        detector = KinematicSuccess(target, depth=label_depth)
        env = PegInHoleRealEnv(cell.driver, cell.camera, target, detector, config.image_size, safety=limits)
        robot = {"robot": target.robot, "target": target.pose.tolist(), "safety": dataclasses.asdict(limits)}
        if label_depth != SUCCESS_DEPTH:
            robot["label_depth"] = label_depth
        noise = getattr(cell.driver, "torque_noise", None)  # the simulated workcell's; a real arm's is its own
        if noise is not None and noise.enabled:
            robot["torque_noise"] = dataclasses.asdict(noise)
        if drawn_grasps:
            robot[DRAWN_GRASPS_KEY] = True
        if slot_shift:
            robot[SLOT_SHIFT_KEY] = slot_shift
        if not (drawn_grasps or slot_shift):
            return EpisodeSource(env, PEG_IN_HOLE_REAL_ID, robot=robot)

        def prepare(seed: int) -> None:
            run_target = target
            if drawn_grasps:
                cell.regrasp(np.random.default_rng(stream_seed(seed, DRAWN_GRASPS_KEY)))
                run_target = cell.grasp_target(target)
            if slot_shift:
                shift = slot_displacement(slot_shift, np.random.default_rng(stream_seed(seed, SLOT_SHIFT_KEY)))
                cell.move_slot(shift)
                run_target = run_target.moved_by(shift)
            env.target = detector.target = run_target

        return EpisodeSource(env, PEG_IN_HOLE_REAL_ID, robot=robot, prepare=prepare)

    try:
        return _collect_locked(out, config, progress, robot_source, close_env=False)
    finally:
        if drawn_grasps:
            cell.nominal_grasp()
        if slot_shift:
            cell.move_slot(np.zeros(2))


def drawn_grasps_of(robot: Mapping[str, Any]) -> bool:
    """Whether a robot dataset's description (``cfpred_robot``) says its runs drew their grasps
    (:func:`collect_on_robot`'s ``drawn_grasps``); only such datasets record it."""
    return bool(robot.get(DRAWN_GRASPS_KEY, False))


def slot_shift_of(robot: Mapping[str, Any]) -> float:
    """The radius (m) of the slot's displacement in a robot dataset's runs (:func:`collect_on_robot`'s
    ``slot_shift``; 0 where its description, ``cfpred_robot``, records none: the slot stayed)."""
    return float(robot.get(SLOT_SHIFT_KEY, 0.0))


def _collect_locked(
    out: Path,
    config: CollectionConfig,
    progress: bool,
    open_source: Callable[[], EpisodeSource],
    close_env: bool,
    workers: int = 1,
) -> Path:
    """Collects into ``out`` from the source ``open_source`` gives, under ``out``'s lock; closes the source's
    env after when ``close_env`` (a robot env's cell belongs to the caller)."""
    out = Path(out).resolve()  # Minari resolves relative paths against its own root
    with directory_lock(out):
        source = open_source()
        try:
            return _collect(out, config, progress, source, workers)
        finally:
            if close_env:
                source.env.close()


def _collect(out: Path, config: CollectionConfig, progress: bool, source: EpisodeSource, workers: int) -> Path:
    """:func:`collect` under its lock, with the source's env open and ``workers - 1`` helpers (a simulator's)."""
    from tqdm import tqdm

    partial = out.with_name(out.name + ".partial")
    claim_output(out, "dataset")
    check_fits_in_memory(config)
    if out.exists():
        if not _holds_collection(out, config, source):
            raise FileExistsError(f"{out} already exists; choose another --out or remove it")
        shutil.rmtree(partial, ignore_errors=True)  # a run killed after its dataset was in place left this
        return out
    shards = partial / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    config_file = partial / "collection_config.json"
    started = json.loads(config.stored_json())
    if source.robot is not None:  # a robot's shards are not the simulator's, nor another target's
        started["source"] = {"env_id": source.env_id, **source.robot}
    config_json = json.dumps(started, sort_keys=True)
    if config_file.exists() and config_file.read_text() != config_json:
        raise ValueError(
            f"{partial} holds a collection started with another configuration "
            f"({config_file.read_text()}); use the same arguments or remove {partial}"
        )
    config_file.write_text(config_json)

    plan: list[PlannedEpisode] = []
    total = None if config.by_transitions else config.runs
    ahead = EpisodesAhead(config, partial, workers) if workers > 1 else None
    try:
        with tqdm(total=total, desc="collect", unit="run", disable=not progress) as bar:
            for planned, left in episode_plan(config, shards):
                plan.append(planned)
                path = shard_path(shards, planned.index)
                if ahead is not None:
                    ahead.publish(planned.index, left)
                if read_shard(path) is None and not (ahead is not None and ahead.take(planned, path)):
                    controller = planned.make_controller(config)
                    episode = run_collection_episode(source, controller, config.seed + planned.index, planned.max_steps)
                    write_shard(path, episode)
                bar.update(1)
    finally:
        if ahead is not None:
            ahead.stop()
    _assemble(shards, partial / "dataset", config, source, plan)
    os.replace(partial / "dataset", out)
    shutil.rmtree(partial)
    return out
