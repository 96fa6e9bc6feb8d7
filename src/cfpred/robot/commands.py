"""``cfpred robot ...``: the real robot's workflow, each step also runnable against the simulated workcell.

``--robot simulated`` (the default) runs the same code on :class:`~cfpred.robot.workcell.SimulatedWorkcell`;
``--robot franka`` on the arm at ``--host`` (or ``$CFPRED_ROBOT_IP``) with the ``robot`` extra installed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import click
import numpy as np

from cfpred.robot.driver import RobotFault
from cfpred.robot.target import TaughtTarget

ROBOTS = ("simulated", "franka")
"""The ``--robot`` choices."""
RobotName = Literal["simulated", "franka"]

_GUIDE_PROMPT = (
    "Hand-guide the arm (hold the enabling button and the guiding buttons on the hand) until the grasped peg "
    "stands aligned at the hole entrance, just above it; release, then press Enter"
)


@click.group()
def robot() -> None:
    """The real robot's workflow (on the simulated workcell by default)."""


@robot.command()
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The target file.")
@click.option("--robot", "robot_name", type=click.Choice(ROBOTS), default="simulated", show_default=True)
@click.option("--host", envvar="CFPRED_ROBOT_IP", help="The Franka's FCI address (default: $CFPRED_ROBOT_IP).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="The simulated workcell's.")
@click.option("--force", is_flag=True, help="Replace an existing target file.")
def teach(out: Path, robot_name: RobotName, host: str | None, seed: int, force: bool) -> None:
    """Record the taught target: the end-effector pose with the peg aligned at the hole entrance."""
    if out.exists() and not force:
        raise click.ClickException(f"{out} exists: pass --force to replace the taught target")
    if robot_name == "franka":
        if not host:
            raise click.UsageError("--robot franka needs --host (or $CFPRED_ROBOT_IP)")
        from cfpred.robot.franka import FrankaPanda

        try:
            driver = FrankaPanda(host)
        except (ImportError, RobotFault) as error:
            raise click.ClickException(str(error)) from error
        try:
            click.prompt(_GUIDE_PROMPT, default="", show_default=False, prompt_suffix=" ")
            reading = driver.read()
        finally:
            driver.close()
        target = TaughtTarget(reading.ee_pose, reading.joints, robot="franka")
    else:
        from cfpred.robot.workcell import SimulatedWorkcell

        workcell = SimulatedWorkcell(seed=seed)
        target = workcell.teach()
        workcell.close()
    target.save(out)
    position = np.round(target.pose[:3, 3], 4).tolist()
    click.echo(f"taught target at {position} m (base frame) on the {robot_name} robot, written to {out}")


@click.command("train-success-classifier")
@click.option("--dataset", "dataset_dir", type=click.Path(file_okay=False, path_type=Path), required=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Directory of the pair.")
@click.option("--steps", type=click.IntRange(min=1), default=5_000, show_default=True, help="Steps per classifier.")
@click.option("--seeds", default="0,1", show_default=True, help="The two classifiers' seeds.")
def train_success_classifier(dataset_dir: Path, out: Path, steps: int, seeds: str) -> None:
    """Train the two success classifiers of the real robot's reward; print their held-out error rates."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.robot.classifiers import figures_table, train_success_classifiers
    from cfpred.threads import use_available_cores

    try:
        first, second = (int(seed) for seed in seeds.split(","))
    except ValueError as error:
        raise click.BadParameter(f"--seeds must be two integers, as in 0,1; got {seeds!r}") from error
    use_available_cores()
    try:
        figures = train_success_classifiers(load_dataset(dataset_dir), out, steps, (first, second), str(dataset_dir))
    except (DatasetError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    click.echo(figures_table(figures))
    click.echo(f"classifiers written to {out / 'first'} and {out / 'second'}")
