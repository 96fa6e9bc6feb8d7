"""``cfpred robot ...``: the real robot's workflow, each step also runnable against the simulated workcell.

``--robot simulated`` (the default) runs the same code on :class:`~cfpred.robot.workcell.SimulatedWorkcell`;
``--robot franka`` on the arm at ``--host`` (or ``$CFPRED_ROBOT_IP``) with the ``robot`` extra installed.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import click
import numpy as np

from cfpred.cli.options import (
    TORQUE_THRESHOLDS,
    camera_option,
    collection_config,
    collection_options,
    config_option,
    host_option,
)
from cfpred.data.config import CollectionConfig
from cfpred.data.dataset import ROBOT_STOP_KEYS
from cfpred.experiments.grasp_labels import LABEL_EPISODES
from cfpred.experiments.safety_study import SCALES
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.rl.config import PolicyTrainConfig
from cfpred.robot.abort import AbortKey, RunAborted
from cfpred.robot.cells import CELLS, MAX_SLOT_SHIFT
from cfpred.robot.driver import CameraFault, RobotFault
from cfpred.robot.safety import SafetyLimits
from cfpred.robot.success import LABEL_DEPTH
from cfpred.robot.target import TargetError, TaughtTarget
from cfpred.task import SUCCESS_DEPTH

if TYPE_CHECKING:
    from cfpred.data import OfflineDataset
    from cfpred.robot.target import GraspGeometry

RobotName = Literal["simulated", "franka"]

_GUIDE_PROMPT = (
    "Hand-guide the arm (hold the enabling button and the guiding buttons on the hand) until the grasped peg "
    "stands aligned at the hole entrance, just above it; release, then press Enter"
)


def cell_options(command: Any) -> Any:
    """The options of a command that drives the robot through the real robot's env: the taught target
    (``target_file``), the cell (``robot_name``, ``robot_host``, ``camera``) and the safety monitor's torque
    stop (``torque_thresholds``)."""
    options = (
        click.option(
            "--target",
            "target_file",
            type=click.Path(dir_okay=False, path_type=Path),
            required=True,
            help="The taught target (cfpred robot teach).",
        ),
        click.option("--robot", "robot_name", type=click.Choice(CELLS), default="simulated", show_default=True),
        host_option,
        camera_option,
        config_option("--torque-thresholds", SafetyLimits, "torque_thresholds", TORQUE_THRESHOLDS),
    )
    for option in reversed(options):
        command = option(command)
    return command


@click.group()
def robot() -> None:
    """The real robot's workflow (on the simulated workcell by default)."""


@robot.command()
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The target file.")
@click.option("--robot", "robot_name", type=click.Choice(CELLS), default="simulated", show_default=True)
@host_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="The simulated workcell's.")
@click.option(
    "--joints",
    "joints_text",
    default=None,
    help="The Franka: move slowly to these 7 joint angles (rad, comma-separated) and record the pose there, "
    "without hand-guiding (a target taught before; the dry run on franky-sim).",
)
@click.option("--force", is_flag=True, help="Replace an existing target file.")
def teach(
    out: Path, robot_name: RobotName, robot_host: str | None, seed: int, joints_text: str | None, force: bool
) -> None:
    """Record the taught target: the end-effector pose with the peg aligned at the hole entrance."""
    if out.exists() and not force:
        raise click.ClickException(f"{out} exists: pass --force to replace the taught target")
    if joints_text is not None and robot_name != "franka":
        raise click.UsageError("--joints moves a Franka: it goes with --robot franka")
    if robot_name == "franka":
        if not robot_host:
            raise click.UsageError("--robot franka needs --host (or $CFPRED_ROBOT_IP)")
        joints = None if joints_text is None else _joint_angles(joints_text)
        from cfpred.robot.franka import FrankaPanda

        try:
            driver = FrankaPanda(robot_host)
            try:
                if joints is None:
                    click.prompt(_GUIDE_PROMPT, default="", show_default=False, prompt_suffix=" ")
                    reading = driver.read()
                else:
                    reading = driver.move_to_joints(joints)
            finally:
                driver.close()
        except (ImportError, RobotFault) as error:
            raise click.ClickException(str(error)) from error
        target = TaughtTarget(reading.ee_pose, reading.joints, robot="franka")
    else:
        from cfpred.robot.workcell import SimulatedWorkcell

        workcell = SimulatedWorkcell(seed=seed)
        target = workcell.teach()
        workcell.close()
    target.save(out)
    position = np.round(target.pose[:3, 3], 4).tolist()
    click.echo(f"taught target at {position} m (base frame) on the {robot_name} robot, written to {out}")


def _joint_angles(text: str) -> np.ndarray:
    """Seven finite joint angles from ``--joints``; a clear error otherwise."""
    try:
        joints = np.array([float(value) for value in text.split(",")])
    except ValueError as error:
        raise click.BadParameter(f"--joints must be 7 comma-separated angles (rad), got {text!r}") from error
    if joints.shape != (7,) or not np.all(np.isfinite(joints)):
        raise click.BadParameter(f"--joints must be 7 finite angles (rad), got {text!r}")
    return joints


@robot.command("collect")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Dataset directory.")
@cell_options
@collection_options
@click.option(
    "--label-depth",
    type=click.FloatRange(min=0, min_open=True),
    default=LABEL_DEPTH,
    show_default=True,
    help=f"Depth beyond the taught target (m) at which the success labels call an insertion: past the task's "
    f"{SUCCESS_DEPTH:g}, a margin for the classifiers trained on them; the hole must be deeper.",
)
@click.option(
    "--drawn-grasps/--taught-grasps",
    default=False,
    show_default=True,
    help="Re-grasp the peg before each run at a grasp drawn from the online ranges, the target and the labels "
    "following it (on the Franka the operator sets it, and --grasp-geometry says where the fingers hold the peg).",
)
@click.option(
    "--grasp-geometry",
    type=(float, float),
    default=None,
    metavar="HOLD TIP",
    help="Franka only, for --drawn-grasps: m from the end-effector to the point the fingers hold, and from there "
    "to the peg's tip, measured on the peg at the taught grasp.",
)
@click.option(
    "--grasp-width",
    type=click.FloatRange(0.0, min_open=True),
    default=None,
    help="The peg's width (m): each re-grasp is a grasp by the hand on the fed peg (the Franka Hand on the peg "
    "the operator feeds, or the simulated workcell's fingers); without it the peg is re-seated or placed.",
)
@click.option(
    "--slot-shift",
    type=click.FloatRange(0.0, MAX_SLOT_SHIFT),
    default=0.0,
    show_default=True,
    help="Radius (m) of each run's random slot displacement, the target and the labels moved with the slot (on "
    "the Franka the operator moves it by the displacement asked); 0 keeps it where the target was taught.",
)
@click.pass_context
def collect(
    context: click.Context,
    out: Path,
    target_file: Path,
    robot_name: RobotName,
    robot_host: str | None,
    camera: str,
    torque_thresholds: tuple[float, ...],
    label_depth: float,
    drawn_grasps: bool,
    grasp_geometry: tuple[float, float] | None,
    grasp_width: float | None,
    slot_shift: float,
    **values: Any,
) -> None:
    """Collect the offline PBVS and random runs on the robot (resumable): the slot where the target was taught
    (or moved by up to --slot-shift), success labels from the arm's pose, every step under the safety monitor."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.robot.target import GraspGeometry

    config = collection_config(context, randomize_slot=False, **values)
    if drawn_grasps and robot_name == "franka" and grasp_geometry is None:
        raise click.UsageError(
            "--drawn-grasps on the Franka needs --grasp-geometry HOLD TIP (where the fingers hold the peg), so that "
            "the target and the labels can follow each grasp"
        )
    cell = (robot_name, robot_host, camera, target_file, torque_thresholds)
    try:
        geometry = None if grasp_geometry is None else GraspGeometry(*grasp_geometry)
        with AbortKey():  # Ctrl+C from here on: the arm at rest, the episodes collected so far kept
            _collect_in_cell(
                out,
                config,
                *cell,
                grasp_width,
                geometry,
                label_depth=label_depth,
                drawn_grasps=drawn_grasps,
                slot_shift=slot_shift,
            )
    except RunAborted as error:
        raise click.ClickException(f"{error}; the same command continues the collection") from error
    except KeyboardInterrupt as error:  # Ctrl+C twice
        raise click.ClickException("interrupted (Ctrl+C); the same command continues the collection") from error
    except (TargetError, FileExistsError, ValueError, ImportError, RobotFault, CameraFault) as error:
        raise click.ClickException(str(error)) from error
    try:
        dataset = load_dataset(out)
    except DatasetError as error:
        raise click.ClickException(str(error)) from error
    click.echo(describe_collection(dataset, config.max_steps))
    click.echo(f"dataset written to {out}")


def _collect_in_cell(
    out: Path,
    config: CollectionConfig,
    robot_name: RobotName,
    host: str | None,
    camera: str,
    target_file: Path,
    thresholds: tuple[float, ...] | None,
    grasp_width: float | None,
    grasp_geometry: GraspGeometry | None,
    **runs: Any,
) -> None:
    """``robot collect``'s collection: the cell opened (with the hand at ``grasp_width`` and the peg's
    ``grasp_geometry`` when given), the runs collected through it as ``runs`` (``collect_on_robot``'s label
    depth, grasps and slot displacement) say, the cell closed."""
    from cfpred.data.collection import collect_on_robot

    cell, target, safety = _open_robot_cell(
        robot_name,
        config.image_size,
        host,
        camera,
        target_file,
        thresholds,
        grasp_width=grasp_width,
        grasp_geometry=grasp_geometry,
    )
    try:
        collect_on_robot(out, config, cell, target, safety, **runs)
    finally:
        cell.close()


def _open_robot_cell(
    robot_name: RobotName,
    image_size: int,
    host: str | None,
    camera: str,
    target_file: Path,
    thresholds: tuple[float, ...] | None,
    grasp_width: float | None = None,
    grasp_geometry: GraspGeometry | None = None,
) -> tuple[Any, TaughtTarget, SafetyLimits]:
    """The cell a robot command drives (its hand and the peg's grasp geometry as given), the taught target
    (refused unless taught on that robot) and the safety limits at ``thresholds``, the Franka's own reflex set
    from them (:func:`cfpred.robot.cells.open_cell`)."""
    from cfpred.robot.cells import open_cell

    safety = SafetyLimits.with_torque_thresholds(thresholds)
    target = TaughtTarget.load(target_file).require_robot(robot_name)
    cell = open_cell(
        robot_name,
        image_size,
        host=host if robot_name == "franka" else None,
        camera=camera,
        torque_thresholds=safety.torque_thresholds,
        grasp_width=grasp_width,
        grasp_geometry=grasp_geometry,
    )
    return cell, target, safety


def describe_collection(dataset: OfflineDataset, max_steps: int) -> str:
    """Per controller: episodes, how many inserted, how many the safety monitor or a reflex stopped, and how
    many a transition budget cut short (a controller's last episode, truncated before ``max_steps``)."""
    ends = np.flatnonzero(np.r_[np.diff(dataset.episode_index) != 0, True])
    lengths = np.bincount(dataset.episode_index)
    safety_stops, reflexes = (dataset.infos[key][dataset.next_obs_index[ends]] for key in ROBOT_STOP_KEYS)
    short = dataset.truncated[ends] & (lengths < max_steps) & ~safety_stops & ~reflexes
    lines = []
    for name in sorted(set(dataset.episode_controllers)):
        episodes = np.flatnonzero(dataset.episode_controllers == name)
        inserted = int(dataset.terminated[ends[episodes]].sum())
        lines.append(
            f"{name}: {len(episodes)} episodes, {inserted} inserted, {int(safety_stops[episodes].sum())} stopped "
            f"by the safety monitor, {int(reflexes[episodes].sum())} by a reflex, {int(short[episodes].sum())} cut "
            "by the transition budget"
        )
    return "\n".join(lines)


@robot.command("label-grasps")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help="The round's directory.")
@cell_options
@click.option(
    "--classifiers",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    required=True,
    help="The pair to question (cfpred train-success-classifier: first/, second/).",
)
@click.option("--episodes", type=click.IntRange(min=1), default=LABEL_EPISODES, show_default=True)
@click.option("--round", "index", type=click.IntRange(min=0), default=0, show_default=True, help="The round's number.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the grasps and resets.")
@config_option("--success-frames", PolicyTrainConfig, "success_frames", click.IntRange(min=1))
def label_grasps(
    out: Path,
    target_file: Path,
    classifiers: Path,
    robot_name: RobotName,
    robot_host: str | None,
    camera: str,
    torque_thresholds: tuple[float, ...] | None,
    episodes: int,
    index: int,
    seed: int,
    success_frames: int,
) -> None:
    """A labelling round for the success pair: PBVS episodes at drawn grasps, each of the pair's calls put to
    the operator; the answers train the pair again (train-success-classifier --operator-labels OUT)."""
    from cfpred.experiments.grasp_labels import label_round
    from cfpred.representations.model import RepresentationError
    from cfpred.representations.success_classifiers import CLASSIFIER_DIRS, ClassifierPair

    try:
        pair = ClassifierPair(classifiers / CLASSIFIER_DIRS[0], classifiers / CLASSIFIER_DIRS[1])
        cell, target, safety = _open_robot_cell(
            robot_name, pair.image_size, robot_host, camera, target_file, torque_thresholds
        )
    except (RepresentationError, TargetError, ValueError, ImportError, RobotFault, CameraFault) as error:
        raise click.ClickException(str(error)) from error
    try:
        with AbortKey():  # Ctrl+C: the arm at rest; the same command plays the round again
            figures = label_round(
                cell, target, pair, out, index, episodes, seed, safety, success_frames, detector_id=pair.identity
            )
    except RunAborted as error:
        raise click.ClickException(f"{error}; the same command plays the round again") from error
    except (RobotFault, CameraFault, ValueError) as error:
        raise click.ClickException(str(error)) from error
    finally:
        cell.close()
    missed = "" if figures.missed is None else f", {figures.missed} insertions it missed"
    click.echo(
        f"round {index}: {figures.episodes} episodes, the pair called {figures.calls} ({figures.overruled} overruled"
        f"{missed}), {figures.robot_seconds / 60:.1f} robot minutes"
    )
    click.echo(f"next: cfpred train-success-classifier --dataset DATASET --out NEW_PAIR --operator-labels {out}")


@robot.command("safety-study")
@click.option("--scales", default=",".join(f"{scale:g}" for scale in SCALES), show_default=True)
@click.option("--episodes", type=click.IntRange(min=1), default=30, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=10, show_default=True, help="Episode i uses seed + i.")
@click.option("--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the rows.")
def safety_study(scales: str, episodes: int, seed: int, json_file: Path | None) -> None:
    """PBVS on the simulated workcell under the safety monitor at torque thresholds scaled from libfranka's
    example values: how many insert, and how many the torque stop cuts short (and how deep)."""
    from cfpred.experiments.safety_study import pbvs_under_thresholds, study_table
    from cfpred.files import write_json

    try:
        chosen = tuple(float(scale) for scale in scales.split(","))
        rows = pbvs_under_thresholds(chosen, episodes, seed)
    except ValueError as error:
        raise click.BadParameter(f"--scales must be positive numbers, as in 1,2.5: {error}") from error
    click.echo(study_table(rows))
    if json_file is not None:
        write_json(json_file, {"episodes": episodes, "seed": seed, "rows": rows})


@click.command("train-success-classifier")
@click.option("--dataset", "dataset_dir", type=click.Path(file_okay=False, path_type=Path), required=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Directory of the pair.")
@config_option("--steps", RepresentationTrainConfig, "steps", click.IntRange(min=1))
@click.option("--seeds", default="0,1", show_default=True, help="The two classifiers' seeds.")
@config_option(
    "--positive-fraction",
    RepresentationTrainConfig,
    "positive_fraction",
    click.FloatRange(0, 1, min_open=True, max_open=True),
)
@click.option(
    "--operator-labels",
    "label_runs",
    multiple=True,
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    help="A robot run trained with --review-success, or a robot label-grasps round: its operator's labels join "
    "the training images (repeatable).",
)
@config_option("--label-fraction", RepresentationTrainConfig, "label_fraction", click.FloatRange(0, 1, max_open=True))
@config_option("--device", RepresentationTrainConfig, "device", str)
def train_success_classifier(
    dataset_dir: Path,
    out: Path,
    steps: int,
    seeds: str,
    positive_fraction: float,
    label_runs: tuple[Path, ...],
    label_fraction: float,
    device: str,
) -> None:
    """Train the two success classifiers of the real robot's reward; print their held-out error rates."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.representations.success_classifiers import figures_table, train_success_classifiers
    from cfpred.robot.labels import load_labels
    from cfpred.threads import use_available_cores

    try:
        first, second = (int(seed) for seed in seeds.split(","))
    except ValueError as error:
        raise click.BadParameter(f"--seeds must be two integers, as in 0,1; got {seeds!r}") from error
    use_available_cores()
    try:
        dataset = load_dataset(dataset_dir)
        side = dataset.observations["image"].shape[1] if "image" in dataset.observations else 0
        labels = load_labels(label_runs, side) if label_runs else None
        figures = train_success_classifiers(
            dataset,
            out,
            steps,
            (first, second),
            str(dataset_dir),
            positive_fraction=positive_fraction,
            operator_labels=labels,
            label_fraction=label_fraction,
            device=device,
        )
    except (DatasetError, ValueError) as error:  # LabelError too
        raise click.UsageError(str(error)) from error
    click.echo(figures_table(figures))
    click.echo(f"classifiers written to {out / 'first'} and {out / 'second'}")
