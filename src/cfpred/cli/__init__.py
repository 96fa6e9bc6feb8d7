"""The ``cfpred`` command and its subcommands."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from cfpred.cli.bench import bench
from cfpred.cli.experiment import DIRECTORY, experiment
from cfpred.cli.options import (
    DISCOUNTS,
    LAYER_SIZES,
    TORQUE_THRESHOLDS,
    camera_option,
    collection_config,
    collection_options,
    config_option,
    host_option,
    monte_carlo_options,
)
from cfpred.cli.robot import robot, train_success_classifier
from cfpred.controllers.settings import CONTROLLER_NAMES
from cfpred.experiments.pipeline import DEFAULT_PROFILE, PROFILES
from cfpred.experiments.scenarios import SWEEP, TRIALS
from cfpred.gvf.config import BEHAVIOURS, CORRECTIONS, GVFTrainConfig
from cfpred.representations.config import KINDS, RepresentationTrainConfig
from cfpred.rl.config import ALGORITHMS, ROBOTS, PolicyTrainConfig
from cfpred.rl.rewards import REWARDS
from cfpred.rl.run_dir import KEPT_POLICIES, KeptPolicy
from cfpred.rl.states import STATES
from cfpred.robot.abort import RunAborted
from cfpred.robot.cells import MAX_SLOT_SHIFT
from cfpred.robot.driver import CameraFault, RobotFault
from cfpred.robot.interventions import INTERVENTIONS
from cfpred.tables import json_line

if TYPE_CHECKING:
    from cfpred.controllers.settings import ControllerName
    from cfpred.experiments.pipeline import ProfileName
    from cfpred.representations.config import RepresentationKind

POSE_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
"""The relative pose's components, the GVF cumulant's order (position, then rotation vector)."""


@click.group()
@click.version_option(package_name="cfpred")
@click.option("-v", "--verbose", is_flag=True, help="Also log the details (DEBUG).")
@click.option(
    "-q", "--quiet", is_flag=True, help="Log warnings only: no progress lines (a stage's progress bar still shows)."
)
def cli(verbose: bool, quiet: bool) -> None:
    """cfpred: counterfactual predictions for robotic RL (simulated Franka peg-in-hole)."""
    if verbose and quiet:
        raise click.UsageError("give at most one of -v/--verbose and -q/--quiet")
    configure_logging(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)


class _StandardError(logging.StreamHandler):
    """A log handler that writes to ``sys.stderr`` as it is at each record (a test runner swaps it), not as
    it was when the handler was made."""

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, _: Any) -> None:
        pass


def configure_logging(level: int) -> None:
    """Sends cfpred's log (progress lines, warnings) to standard error at ``level``, one plain line per
    record. Set on the ``cfpred`` logger, not the root, so that a program that imports cfpred keeps its own
    (its records still reach the root's handlers, a test's log capture among them)."""
    handler = _StandardError()
    handler.setFormatter(logging.Formatter("%(message)s"))
    package = logging.getLogger("cfpred")
    package.handlers = [handler]
    package.setLevel(level)


@cli.command()
@click.option(
    "--controller",
    "controller_name",
    type=click.Choice(list(CONTROLLER_NAMES)),
    default="pbvs",
    show_default=True,
    help="Which controller drives the arm (with the offline collection's settings).",
)
@click.option("--episodes", type=click.IntRange(min=1), default=20, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Episode i uses seed + i.")
@click.option(
    "--video",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the first episodes (eye-in-hand | third-person) to this .gif or .mp4.",
)
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the results.")
def rollout(controller_name: ControllerName, episodes: int, seed: int, video: Path | None, as_json: bool) -> None:
    """Run a controller for seeded episodes and print the success rate."""
    import gymnasium as gym

    from cfpred.controllers.factory import make_controller
    from cfpred.envs import PEG_IN_HOLE_ID
    from cfpred.rollout import run_episodes

    env = gym.make(PEG_IN_HOLE_ID, render_mode="rgb_array" if video else None)
    controller = make_controller(controller_name, seed=seed)
    try:
        summary = run_episodes(env, controller, episodes, seed=seed, video_path=video)
    except (ValueError, ImportError) as error:
        raise click.UsageError(str(error)) from error
    finally:
        env.close()
    click.echo(
        f"{controller_name}: success rate {summary.success_rate:.2f} over {summary.episodes} episodes, "
        f"mean {summary.mean_steps:.1f} steps"
    )
    if video is not None:
        click.echo(f"video written to {video}")
    if as_json:
        click.echo(json_line({k: v for k, v in summary.to_json().items() if k != "results"}))


@cli.command()
@click.option("--out", type=DIRECTORY, required=True, help="Dataset directory to create.")
@collection_options
@click.option("--fixed-slot", is_flag=True, help="Hold the slot at the centre of its ranges (the paper's real world).")
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Processes that collect episodes, each on a core (default: one per idle core); the dataset is the same.",
)
@click.pass_context
def collect(context: click.Context, out: Path, fixed_slot: bool, workers: int | None, **values: Any) -> None:
    """Collect offline runs with PBVS and random controllers into a Minari dataset (resumable)."""
    from cfpred.data import collect as collect_dataset
    from cfpred.threads import thread_count

    config = collection_config(context, randomize_slot=not fixed_slot, **values)
    try:
        collect_dataset(out, config, workers=workers or thread_count())
    except (FileExistsError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    click.echo(f"dataset written to {out}")


@cli.command("train-gvf")
@click.option("--dataset", "dataset_dir", type=DIRECTORY, required=True)
@click.option("--out", type=DIRECTORY, required=True, help="Model directory.")
@config_option("--steps", GVFTrainConfig, "steps", click.IntRange(min=1))
@config_option("--correction", GVFTrainConfig, "correction", click.Choice(list(CORRECTIONS)))
@config_option("--behaviour", GVFTrainConfig, "behaviour", click.Choice(list(BEHAVIOURS)))
@config_option("--rho-clip", GVFTrainConfig, "rho_clip", click.FloatRange(min=0))
@config_option("--layer-norm", GVFTrainConfig, "layer_norm", bool)
@config_option("--batch-size", GVFTrainConfig, "batch_size", click.IntRange(min=1))
@config_option("--separate-networks", GVFTrainConfig, "separate_networks", bool)
@config_option("--joints/--no-joints", GVFTrainConfig, "read_joints", bool)
@config_option("--image-shift", GVFTrainConfig, "image_shift", click.IntRange(min=0))
@config_option("--checkpoint-interval", GVFTrainConfig, "checkpoint_interval", click.IntRange(min=1))
@config_option("--seed", GVFTrainConfig, "seed", click.IntRange(min=0))
@config_option("--device", GVFTrainConfig, "device", str)
def train_gvf_command(dataset_dir: Path, out: Path, **settings: Any) -> None:
    """Learn counterfactual GVFs offline (Algorithm 1); resumes from OUT's checkpoint."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.gvf import train_gvf
    from cfpred.gvf.learner import resampling_text
    from cfpred.gvf.model import read_config as read_gvf_config
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        dataset = load_dataset(dataset_dir)
        train_gvf(dataset, out, GVFTrainConfig(**settings), dataset_path=str(dataset_dir))
    except (DatasetError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    click.echo(f"model written to {out}")
    resampling = read_gvf_config(out)["resampling"]
    if resampling is not None:
        click.echo(resampling_text(resampling))


@cli.command("train-representation")
@click.option(
    "--kind",
    type=click.Choice(list(KINDS)),
    required=True,
    help="classifier: success vs failure images; pose: the relative pose from the image (the paper's baselines).",
)
@click.option("--dataset", "dataset_dir", type=DIRECTORY, required=True)
@click.option("--out", type=DIRECTORY, required=True, help="Model directory.")
@config_option("--steps", RepresentationTrainConfig, "steps", click.IntRange(min=1))
@config_option("--seed", RepresentationTrainConfig, "seed", click.IntRange(min=0))
@config_option("--device", RepresentationTrainConfig, "device", str)
def train_representation_command(kind: RepresentationKind, dataset_dir: Path, out: Path, **settings: Any) -> None:
    """Train a baseline image representation offline; print its held-out accuracy; resumes from OUT."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.representations.train import describe, train_representation
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        config = RepresentationTrainConfig(kind=kind, **settings)
        figures = train_representation(load_dataset(dataset_dir), out, config, dataset_path=str(dataset_dir))
    except (DatasetError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    click.echo(f"{kind} model written to {out}; {describe(figures)}")


@cli.command("eval-gvf")
@click.option("--model", "model_dir", type=DIRECTORY, required=True)
@click.option(
    "--dataset",
    "dataset_dir",
    type=DIRECTORY,
    default=None,
    help="Score on held-out states of this dataset (the model's own).",
)
@click.option(
    "--test-dataset",
    "test_dir",
    type=DIRECTORY,
    default=None,
    help="Score on states of this dataset, one none of the models trained on (all its episodes; collect it with "
    "a seed of its own): models trained on different datasets compare on the same states.",
)
@click.option(
    "--on-policy",
    "policy_run",
    type=DIRECTORY,
    default=None,
    help="Score on states that this finished train-policy run's policy visits instead.",
)
@click.option(
    "--compare",
    "compare_dirs",
    type=DIRECTORY,
    multiple=True,
    help="Other models (e.g. trained with --correction none) scored on the same targets.",
)
@monte_carlo_options
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the figures.")
def eval_gvf(
    model_dir: Path,
    dataset_dir: Path | None,
    test_dir: Path | None,
    policy_run: Path | None,
    compare_dirs: tuple[Path, ...],
    states: int,
    rollouts: int,
    horizon: int,
    seed: int,
    as_json: bool,
) -> None:
    """Score GVF models against Monte-Carlo demon returns on held-out states, a test collection's states or a
    policy's states."""
    from cfpred.data import DatasetError, load_dataset
    from cfpred.experiments.policy_states import evaluate_on_policy_states
    from cfpred.gvf import GVFModelError
    from cfpred.gvf.evaluation import evaluate_models
    from cfpred.tables import format_table

    if sum(given is not None for given in (dataset_dir, test_dir, policy_run)) != 1:
        raise click.UsageError(
            "give exactly one of --dataset (held-out states), --test-dataset (a test collection's states) and "
            "--on-policy (a policy's states)"
        )
    models = [model_dir, *compare_dirs]
    try:
        if policy_run is not None:
            report = evaluate_on_policy_states(models, policy_run, states, rollouts, horizon, seed)
        else:
            dataset = load_dataset(dataset_dir or test_dir)
            unseen = test_dir is not None
            report = evaluate_models(models, dataset, states, rollouts, horizon, seed, unseen=unseen)
    except (DatasetError, GVFModelError, FileNotFoundError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    kind = "policy" if policy_run else "test" if test_dir else "held-out"
    rows = [
        [m["model"], m["correction"], r["gamma"], r["r2"], r["nrmse"], r["mc_noise"], *r["r2_per_component"]]
        for m in report["models"]
        for r in m["per_gamma"]
    ]
    click.echo(
        f"GVF vs Monte-Carlo demon returns: {report['states']} {kind} states, {rollouts} rollouts, horizon {horizon}"
    )
    components = [f"R^2 {name}" for name in POSE_COMPONENTS]
    click.echo(format_table(["model", "correction", "gamma", "R^2", "NRMSE", "MC noise", *components], rows))
    if as_json:
        click.echo(json_line(report))


@cli.command("train-policy")
@click.option("--out", type=DIRECTORY, required=True, help="Run directory.")
@config_option("--gvf", PolicyTrainConfig, "gvf", click.Path(file_okay=False))
@config_option("--state", PolicyTrainConfig, "state", click.Choice(list(STATES)))
@config_option("--state-model", PolicyTrainConfig, "state_model", click.Path(file_okay=False, exists=True))
@config_option("--reward", PolicyTrainConfig, "reward", click.Choice(list(REWARDS)))
@config_option("--steps", PolicyTrainConfig, "steps", click.IntRange(min=1))
@config_option("--seed", PolicyTrainConfig, "seed", click.IntRange(min=0))
@config_option("--algo", PolicyTrainConfig, "algo", click.Choice(list(ALGORITHMS)))
@config_option("--pixel-shift", PolicyTrainConfig, "pixel_shift", click.IntRange(min=0))
@config_option("--lam", PolicyTrainConfig, "lam", click.FloatRange(min=0, min_open=True))
@config_option("--success-reward", PolicyTrainConfig, "success_reward", float)
@config_option("--vice-interval", PolicyTrainConfig, "vice_interval", click.IntRange(min=1))
@config_option("--alpha-offset", PolicyTrainConfig, "alpha_offset", float)
@config_option("--stop-penalty", PolicyTrainConfig, "stop_penalty", click.FloatRange(min=0))
@config_option("--force/--no-force", PolicyTrainConfig, "include_force", bool)
@config_option("--action-scale", PolicyTrainConfig, "action_scale", click.FloatRange(min=0, max=1, min_open=True))
@config_option("--target-entropy", PolicyTrainConfig, "target_entropy", float)
@config_option("--hidden", PolicyTrainConfig, "hidden_sizes", LAYER_SIZES)
@config_option("--psi-gammas", PolicyTrainConfig, "psi_gammas", DISCOUNTS)
@config_option("--layer-norm", PolicyTrainConfig, "layer_norm", bool)
@config_option("--train-freq", PolicyTrainConfig, "train_freq", click.IntRange(min=1))
@config_option("--gradient-steps", PolicyTrainConfig, "gradient_steps", click.IntRange(min=1))
@config_option("--n-steps", PolicyTrainConfig, "n_steps", click.IntRange(min=1))
@config_option("--learning-starts", PolicyTrainConfig, "learning_starts", click.IntRange(min=0))
@config_option("--prior-data", PolicyTrainConfig, "prior_data", click.Path(file_okay=False, exists=True))
@config_option("--parallel", PolicyTrainConfig, "parallel", bool)
@config_option("--learner-address", PolicyTrainConfig, "learner_address", str)
@config_option("--device", PolicyTrainConfig, "device", str)
@config_option("--checkpoint-interval", PolicyTrainConfig, "checkpoint_interval", click.IntRange(min=1))
@config_option("--grasp-schedule", PolicyTrainConfig, "grasp_schedule", click.FloatRange(0.0, 1.0, min_open=True))
@click.option(
    "--fixed-slot",
    is_flag=True,
    help="Hold the slot at the centre of its ranges (the paper's real-world training; a GVF of "
    "fixed-slot data implies it).",
)
@config_option("--robot", PolicyTrainConfig, "robot", click.Choice(ROBOTS))
@host_option
@camera_option
@config_option("--target", PolicyTrainConfig, "target", click.Path(dir_okay=False))
@config_option("--success-classifiers", PolicyTrainConfig, "success_classifiers", click.Path(file_okay=False))
@config_option("--torque-noise-std", PolicyTrainConfig, "torque_noise_std", float)
@config_option("--torque-bias", PolicyTrainConfig, "torque_bias", float)
@config_option("--torque-thresholds", PolicyTrainConfig, "torque_thresholds", TORQUE_THRESHOLDS)
@config_option("--success-frames", PolicyTrainConfig, "success_frames", click.IntRange(min=1))
@config_option("--review-success", PolicyTrainConfig, "review_success", bool)
@config_option("--review-below", PolicyTrainConfig, "review_below", click.FloatRange(0.5, 1.0, min_open=True))
@config_option("--success-key", PolicyTrainConfig, "success_key", bool)
@config_option("--grasp-width", PolicyTrainConfig, "grasp_width", click.FloatRange(0.0, min_open=True))
@config_option("--intervention", PolicyTrainConfig, "intervention", click.Choice(list(INTERVENTIONS)))
@config_option("--operator-fraction", PolicyTrainConfig, "operator_fraction", click.FloatRange(0.0, 1.0, max_open=True))
@config_option("--live-view", PolicyTrainConfig, "live_view", click.IntRange(0, 65535), metavar="PORT")
@config_option("--slot-shift", PolicyTrainConfig, "slot_shift", click.FloatRange(0.0, MAX_SLOT_SHIFT))
@config_option("--video-every", PolicyTrainConfig, "video_every", click.IntRange(min=0))
@click.option("--resume", is_flag=True, help="Continue the run in OUT to the same total.")
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the summary.")
def train_policy_command(out: Path, fixed_slot: bool, resume: bool, as_json: bool, **options: Any) -> None:
    """Train SAC (or CrossQ, TQC) online, by default on [psi, F] with the auxiliary reward.

    Each option is a field of PolicyTrainConfig, its help the first sentence of the field's docstring.
    """
    from cfpred.gvf import GVFModelError
    from cfpred.rl.ray_learner import LearnerLost
    from cfpred.rl.train import train_policy
    from cfpred.threads import use_available_cores

    use_available_cores()
    from_environment = click.get_current_context().get_parameter_source("robot_host")
    if options["robot"] != "franka" and from_environment is click.core.ParameterSource.ENVIRONMENT:
        options["robot_host"] = None  # $CFPRED_ROBOT_IP names the Franka; it does not concern other runs
    try:
        config = PolicyTrainConfig(env_kwargs={"randomize_slot": False} if fixed_slot else {}, **options)
        summary = train_policy(config, out, resume=resume)
    except (GVFModelError, FileExistsError, ValueError) as error:  # TargetError, RepresentationError too
        raise click.UsageError(str(error)) from error
    except (ImportError, RobotFault, CameraFault, RunAborted, LearnerLost) as error:  # it resumes from its checkpoint
        raise click.ClickException(f"{error}; --resume continues the run from its last checkpoint") from error
    except KeyboardInterrupt as error:  # Ctrl+C twice on a robot, or once on the simulator
        stopped = "; libfranka stops the arm as the connection closes" if options["robot"] == "franka" else ""
        raise click.ClickException(
            f"interrupted (Ctrl+C){stopped}; --resume continues the run from its last checkpoint"
        ) from error

    click.echo(
        f"final success rate (last 100 episodes) {summary['final_success_rate_100']:.2f} after "
        f"{summary['steps']} steps; steps to 80 %: {summary['steps_to_80']}"
    )
    if as_json:
        click.echo(json_line(summary))


@cli.command()
@click.option("--out", type=DIRECTORY, required=True)
@click.option("--profile", type=click.Choice(list(PROFILES)), default=DEFAULT_PROFILE, show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
def pipeline(out: Path, profile: ProfileName, seed: int) -> None:
    """Collect -> train GVF -> train SAC -> evaluate -> report; a rerun resumes."""
    from cfpred.data import DatasetError
    from cfpred.experiments.pipeline import run_pipeline
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        summary = run_pipeline(out, profile, seed)
    except (DatasetError, ValueError) as error:
        raise click.UsageError(str(error)) from error
    policy = summary["policy"]
    click.echo("GVF R^2 by gamma: " + ", ".join(f"{r['gamma']}: {r['r2']:.2f}" for r in summary["gvf_evaluation"]))
    click.echo(
        f"success rate of the last 100 training episodes {policy['final_success_rate_100']:.2f} after "
        f"{policy['steps']:,} online steps; steps to 80 %: {policy['steps_to_80'] or 'not reached'}; "
        f"report in {out / 'report'}"
    )


@cli.command("evaluate-scenarios")
@click.option("--run", "run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path), required=True)
@click.option("--trials", type=click.IntRange(min=1), default=TRIALS, show_default=True, help="Episodes per scenario.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--sweep", default=",".join(f"{d:g}" for d in SWEEP), show_default=True, help="Slot shifts (m).")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None, help="The Fig. 8 plot (PNG).")
@click.option(
    "--kept-policy",
    "kept",
    type=click.Choice(KEPT_POLICIES),
    default="final",
    show_default=True,
    help="The run's policy to test: its last (final) or that of its best deterministic evaluation.",
)
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the rows.")
def evaluate_scenarios_command(
    run_dir: Path, trials: int, seed: int, sweep: str, plot: Path | None, kept: KeptPolicy, as_json: bool
) -> None:
    """A finished run's policy under the paper's Fig. 7 tests (random grasp, peg moved in the hand, slot
    moved) and a slot-displacement sweep; success rates with 95 % intervals."""
    from cfpred.experiments.scenarios import evaluate_scenarios, scenario_table
    from cfpred.threads import use_available_cores

    try:
        shifts = tuple(float(d) for d in sweep.split(",") if d.strip())
    except ValueError as error:
        raise click.BadParameter(f"--sweep must be comma-separated metres, got {sweep!r}") from error
    if any(not 0 <= d <= 0.05 for d in shifts):
        raise click.BadParameter(f"--sweep shifts must lie in [0, 0.05] m, got {shifts}")
    use_available_cores()
    try:
        rows = evaluate_scenarios(run_dir, trials, seed, shifts, plot, kept)
    except (FileNotFoundError, ValueError, ImportError, RobotFault, CameraFault, RunAborted) as error:
        raise click.ClickException(str(error)) from error
    except KeyboardInterrupt as error:  # Ctrl+C twice on a robot, or once on the simulator
        raise click.ClickException("interrupted (Ctrl+C): no table; run the command again") from error
    click.echo(scenario_table(rows))
    if as_json:
        click.echo(json_line(rows))


@cli.command()
@click.argument("path", type=click.Path(exists=True, file_okay=False, path_type=Path))
def verify(path: Path) -> None:
    """Check a dataset, a GVF or representation model, or a policy run against the digests written with it
    (exit 1 and what is damaged if anything is)."""
    from cfpred.verify import verify_path

    try:
        click.echo(verify_path(path))
    except (ValueError, FileNotFoundError) as error:
        raise click.ClickException(str(error)) from error


cli.add_command(bench)
cli.add_command(experiment)
cli.add_command(robot)
cli.add_command(train_success_classifier)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``cfpred`` console script. A locked output directory and a path the system refuses
    (under a file, without permission, on a full disk) end it with one line and exit code 2, no traceback."""
    from cfpred.files import DirectoryLockedError

    try:
        cli.main(args=argv, prog_name="cfpred")
    except (DirectoryLockedError, OSError) as error:
        click.echo(f"Error: {error}", err=True)
        raise SystemExit(2) from error
