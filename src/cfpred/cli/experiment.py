"""``cfpred experiment NAME``: the experiments and analyses, each printing a table from runs or models.

Every experiment's code lives in a module of this package; the commands here only parse options and print.
The scripts in ``benchmarks/`` are aliases of these commands (``python benchmarks/learning.py ...`` is
``cfpred experiment learning ...``). Modules are imported when their command runs, so that the command line
stays light.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from cfpred.cli.options import DISCOUNTS, TORQUE_THRESHOLDS, config_option, monte_carlo_options
from cfpred.experiments.faults import run_faults
from cfpred.experiments.fig4 import PanelJob
from cfpred.experiments.franka_faults import run_franka_faults
from cfpred.experiments.horizons import probe_horizons
from cfpred.experiments.learning import TARGET_STEPS, run_learning_benchmark, window_report
from cfpred.experiments.panels import PANEL_LETTERS, PANEL_STEPS
from cfpred.experiments.pipeline import PROFILES
from cfpred.experiments.policy_replay import replay_policy
from cfpred.experiments.policy_stops import replay_stops
from cfpred.experiments.protocol import PAIR_RUNS, ProtocolJob
from cfpred.rl.config import ALGORITHMS, PolicyTrainConfig
from cfpred.rl.run_dir import KEPT_POLICIES
from cfpred.robot.cells import MAX_SLOT_SHIFT
from cfpred.sim.scene import SceneConfig
from cfpred.task import SUCCESS_DEPTH

DIRECTORY = click.Path(file_okay=False, path_type=Path)
"""The type of every option of the command line that names a directory (to read or to write)."""
_EXISTING_DIR = click.Path(exists=True, file_okay=False, path_type=Path)


def _default_of(function: Callable[..., Any], name: str) -> Any:
    """The default of parameter ``name`` of ``function``: an option shows the function's own default."""
    return inspect.signature(function).parameters[name].default


def _seeds_text(seeds: tuple[int, ...]) -> str:
    """Seeds as :func:`seed_list` reads them (one seed alone with its comma)."""
    return ",".join(map(str, seeds)) + ("," if len(seeds) == 1 else "")


@click.group()
def experiment() -> None:
    """The paper's experiments (Fig. 4's panels over seeds, on Ray) and the analyses behind the docs."""


def seed_list(value: str, option: str = "--seeds") -> tuple[int, ...]:
    """``N`` (seeds 0 to N-1) or a comma-separated list (one seed alone: ``2,``).

    Raises:
        click.BadParameter: neither, or a negative seed.
    """
    try:
        if "," in value:
            seeds = tuple(int(s) for s in value.split(",") if s.strip())
        else:
            seeds = tuple(range(int(value)))
    except ValueError as error:
        raise click.BadParameter(f"{option} must be a count or comma-separated integers, got {value!r}") from error
    if not seeds or min(seeds) < 0:
        alone = " (a count: no seeds; seed 0 alone is '0,')" if value.strip() == "0" else ""
        raise click.BadParameter(f"{option} must give at least one seed >= 0, got {value!r}{alone}")
    return seeds


_PANEL = click.option("--panel", type=click.Choice(list(PANEL_LETTERS)), required=True, help="Fig. 4's panel.")
_RESULTS = click.option(
    "--results",
    type=DIRECTORY,
    default=Path("results/fig4"),
    show_default=True,
    help="Where finished runs' small files, tables and plots go (commit these).",
)
_STEPS = click.option(
    "--steps", type=click.IntRange(min=1), default=PANEL_STEPS, show_default=True, help="Online steps per run."
)


@experiment.command("fig4")
@_PANEL
@click.option(
    "--seeds",
    default=_seeds_text(PanelJob.seeds),
    show_default=True,
    help="A count N (seeds 0 to N-1) or a list: 0,1,2 (one seed: 2,).",
)
@_STEPS
@click.option("--arms", default=None, help="Comma-separated arms of the panel to run (default: all).")
@click.option(
    "--offline",
    type=DIRECTORY,
    default=None,
    help="A pipeline's output with dataset/ and gvf/ (default: built with the paper profile in OUT/offline); "
    "with --offline-per-seed, the directory of the seeds' stages OFFLINE/offline_S (default: OUT).",
)
@config_option("--offline-per-seed", PanelJob, "offline_per_seed", bool)
@click.option("--out", type=DIRECTORY, default=Path("runs/fig4"), show_default=True)
@_RESULTS
@click.option("--address", default=None, help="A running Ray cluster (host:port); default: a local one for the job.")
@click.option("--num-cpus", type=click.IntRange(min=1), default=None, help="CPUs of the local cluster (default: all).")
def fig4_command(panel: str, seeds: str, arms: str | None, **options: Any) -> None:
    """Run a panel's arms x seeds (one Ray task per run), archive them, print the table and verdicts."""
    from cfpred.experiments.fig4 import PanelJob, PanelRunsFailedError, run_panel

    job = PanelJob(
        panel=panel,
        seeds=seed_list(seeds),
        arms=None if arms is None else tuple(a.strip() for a in arms.split(",") if a.strip()),
        **options,
    )
    try:
        click.echo(run_panel(job))
    except PanelRunsFailedError as error:
        click.echo(error.report)
        resume = "run the panel again to resume them from their last checkpoints"
        raise click.ClickException(f"{error}\n{resume}") from error
    except (ValueError, FileExistsError) as error:
        raise click.UsageError(str(error)) from error


@experiment.command("fig4-report")
@click.option(
    "--panel",
    type=click.Choice([*PANEL_LETTERS, "all"]),
    required=True,
    help="Fig. 4's panel, or all: every panel with runs side by side in RESULTS/panels.png, then every verdict.",
)
@_STEPS
@_RESULTS
def fig4_report_command(panel: str, steps: int, results: Path) -> None:
    """Rebuild a panel's table, verdicts and RESULTS/panel_X/panel.png from the archived runs alone."""
    from cfpred.experiments.aggregate import overview_report, panel_report
    from cfpred.experiments.panels import PANELS, panel_named

    try:
        if panel == "all":
            click.echo(overview_report(PANELS, results, steps, plot=results / "panels.png"))
        else:
            root = results / f"panel_{panel}"
            click.echo(panel_report(panel_named(panel), root, steps, plot=root / "panel.png"))
    except ValueError as error:
        raise click.UsageError(str(error)) from error


@experiment.command("fig4-recheck")
@click.argument("run", type=_EXISTING_DIR)
@click.option("--steps", type=click.IntRange(min=1), default=5_000, show_default=True, help="Steps to train again.")
@click.option("--out", type=DIRECTORY, required=True, help="Where the rerun trains (a new directory).")
def fig4_recheck_command(run: Path, steps: int, out: Path) -> None:
    """Train an archived run's first STEPS steps again with this code and compare its episodes with RUN's."""
    from cfpred.experiments.fig4 import recheck_run

    try:
        figures = recheck_run(run, steps, out)
    except (ValueError, FileExistsError) as error:
        raise click.UsageError(str(error)) from error
    verdict = "identical" if figures["identical"] else f"differ from episode {figures['first_difference'] + 1}"
    click.echo(f"{figures['episodes']} episodes trained again ({steps} steps): {verdict} to {run}'s")


@experiment.command("learning")
@click.option("--out", type=DIRECTORY, default=Path("runs/learning"), show_default=True)
@click.option(
    "--seeds",
    default=_seeds_text(_default_of(run_learning_benchmark, "seeds")),
    show_default=True,
    help="Policy seeds: a count N (seeds 0 to N-1) or a list.",
)
@click.option(
    "--offline-seeds",
    default=_seeds_text(_default_of(run_learning_benchmark, "offline_seeds")),
    show_default=True,
    help="Offline stages (pipeline seeds, each its own dataset and GVF): a count N (0 to N-1) or a list.",
)
@click.option(
    "--profile",
    type=click.Choice(list(PROFILES)),
    default=_default_of(run_learning_benchmark, "profile_name"),
    show_default=True,
)
@click.option("--algo", type=click.Choice(list(ALGORITHMS)), default=None, help="Replace the profile's learner.")
@click.option(
    "--image-shift", type=click.IntRange(min=0), default=None, help="Replace the GVF training's random-shift pad."
)
@click.option(
    "--handover-fraction",
    type=click.FloatRange(0, 0.5),
    default=None,
    help="Replace the profile's offline mix: its 400 runs, this fraction of them PBVS handing over to random "
    "(half stay PBVS alone), instead of the paper profile's 20k transitions per controller.",
)
@click.option(
    "--handover-within-budget",
    is_flag=True,
    help="With --handover-fraction on the paper profile: keep its 20k actions per controller, that fraction "
    "of the episodes PBVS handing over to random within the budget.",
)
@config_option("--psi-gammas", PolicyTrainConfig, "psi_gammas", DISCOUNTS)
@click.option("--steps", type=click.IntRange(min=1), default=None, help="Replace the profile's online steps per run.")
def learning_command(
    out: Path,
    seeds: str,
    offline_seeds: str,
    profile: str,
    algo: str | None,
    image_shift: int | None,
    handover_fraction: float | None,
    handover_within_budget: bool,
    psi_gammas: tuple[float, ...] | None,
    steps: int | None,
) -> None:
    """A profile's online stage for several policy seeds on one or more offline stages: steps to 50 / 80 / 90 %.

    Offline stage O (the dataset and GVF of `pipeline --seed O`) is built once in OUT/offline_O, then one
    online run per policy seed in OUT/offline_O/seed_S/policy. Every stage resumes when run again, so runs
    can go in separate processes (one at a time with the parallel learner on 2 cores) and a last call with
    all seeds prints the table, with the offline stage's share of the variance when there are several.
    """
    from cfpred.experiments.learning import report
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        summaries = run_learning_benchmark(
            out,
            seed_list(seeds),
            profile,
            algo,
            image_shift,
            handover_fraction,
            psi_gammas,
            steps,
            seed_list(offline_seeds, "--offline-seeds"),
            handover_within_budget,
        )
    except ValueError as error:
        raise click.UsageError(str(error)) from error
    click.echo(report(summaries))


@experiment.command("sweep-table")
@click.argument("root", type=_EXISTING_DIR)
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Also draw a PNG.")
def sweep_table_command(root: Path, plot: Path | None) -> None:
    """A sweep's table (ROOT/CONFIG/seed_S: steps to 50 / 80 / 90 %, final and deterministic rates) from the
    committed summary.json files alone; --plot draws each config's mean curve with a 95 % bootstrap band."""
    from cfpred.experiments.aggregate import plot_sweep
    from cfpred.experiments.learning import sweep_report

    try:
        click.echo(sweep_report(root))
        if plot is not None:
            plot_sweep(root, plot)
            click.echo(f"plot written to {plot}")
    except FileNotFoundError as error:
        raise click.UsageError(str(error)) from error


@experiment.command("stages-table")
@click.argument("root", type=_EXISTING_DIR)
@click.option(
    "--within",
    type=click.IntRange(min=1),
    default=TARGET_STEPS,
    show_default=True,
    help="Count the runs that reach 90 %% within this many steps (issue 27's target).",
)
@click.option(
    "--against",
    type=_EXISTING_DIR,
    help="A second arm laid out as ROOT (the same stages and policy seeds): compare the two run by run.",
)
def stages_table_command(root: Path, within: int, against: Path | None) -> None:
    """The learning benchmark over offline stages from committed summaries (ROOT/offline_O/seed_S): each run's
    steps to 50 / 80 / 90 %, the runs reaching 90 % in time, and the offline stage's share of the variance;
    with --against, the two arms side by side and the final rate's paired difference."""
    from cfpred.experiments.learning import paired_report, report, stage_summaries

    try:
        click.echo(
            report(stage_summaries(root), within=within) if against is None else paired_report(root, against, within)
        )
    except FileNotFoundError as error:
        raise click.UsageError(str(error)) from error


@experiment.command("success-windows")
@click.argument("runs", nargs=-1, required=True, type=_EXISTING_DIR)
@click.option("--window", type=click.IntRange(min=1), default=_default_of(window_report, "window"), show_default=True)
def success_windows_command(runs: tuple[Path, ...], window: int) -> None:
    """Insertions per window of online steps and the final success rate of each train-policy run, from its
    episodes.csv alone (finished or not)."""
    try:
        click.echo(window_report(list(runs), window))
    except (FileNotFoundError, ValueError) as error:
        raise click.UsageError(str(error)) from error


@experiment.command("policy-stops")
@click.argument("run_dir", type=_EXISTING_DIR)
@click.option(
    "--episodes", type=click.IntRange(min=1), default=_default_of(replay_stops, "episodes"), show_default=True
)
@click.option("--seed", type=click.IntRange(min=0), default=_default_of(replay_stops, "seed"), show_default=True)
@click.option(
    "--sample/--deterministic",
    default=_default_of(replay_stops, "sample"),
    show_default=True,
    help="Sample the policy's actions as training does, or take its mean action as the scenarios do.",
)
@click.option(
    "--drawn-grasps/--taught-grasp",
    default=_default_of(replay_stops, "drawn_grasps"),
    show_default=True,
    help="A grasp drawn for each episode (as training's after the grasp change), or the taught one.",
)
def policy_stops_command(run_dir: Path, episodes: int, seed: int, sample: bool, drawn_grasps: bool) -> None:
    """Where a robot run's policy meets the safety monitor: depth, offset and torque before each stop, how fast
    and how far off the axis each episode's peg arrived at the entrance, and how far psi was off there (its bias
    and each episode's scatter about it; the simulated workcell's ground truth; ~1 s per episode)."""
    from cfpred.experiments.policy_stops import stops_table
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        click.echo(stops_table(replay_stops(run_dir, episodes, seed, sample, drawn_grasps)))
    except (FileNotFoundError, ValueError) as error:
        raise click.UsageError(str(error)) from error


@experiment.command("policy-replay")
@click.argument("run_dir", type=_EXISTING_DIR)
@click.option(
    "--episodes", type=click.IntRange(min=1), default=_default_of(replay_policy, "episodes"), show_default=True
)
@click.option("--seed", type=click.IntRange(min=0), default=_default_of(replay_policy, "seed"), show_default=True)
@click.option("--gvf", "other_gvfs", type=_EXISTING_DIR, multiple=True, help="Another GVF scored on the same states.")
def policy_replay_command(run_dir: Path, episodes: int, seed: int, other_gvfs: tuple[Path, ...]) -> None:
    """Replay a trained policy: where each episode ended and how wrong psi was there (about 2 s per episode)."""
    from cfpred.experiments.policy_replay import report
    from cfpred.threads import use_available_cores

    use_available_cores()
    click.echo(report(replay_policy(run_dir, episodes, seed, other_gvfs=other_gvfs)))


@experiment.command("faults")
@click.option("--work", type=DIRECTORY, default=Path("runs/faults"), show_default=True, help="Emptied, then used.")
@click.option("--kills", type=click.IntRange(min=0), default=_default_of(run_faults, "kills"), show_default=True)
@click.option("--damages", type=click.IntRange(min=0), default=_default_of(run_faults, "damages"), show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=_default_of(run_faults, "seed"), show_default=True)
@click.option(
    "--from",
    "saved",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Print the tables of a saved run's figures (its last line, as committed under results/faults) instead.",
)
def faults_command(work: Path, kills: int, damages: int, seed: int, saved: Path | None) -> None:
    """Kill each long job with SIGKILL at random moments and resume it; damage and edit every kind of
    directory's files; print what resumed identically and what was detected (the last line: the figures as
    JSON)."""
    import json

    from cfpred.experiments.faults import report
    from cfpred.threads import use_available_cores

    if saved is not None:
        click.echo(report(json.loads(saved.read_text())))
        return
    use_available_cores()
    click.echo(report(run_faults(work, kills, damages, seed)))


def _saved_figures_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """``--json FILE`` (also write the figures, to commit under results/) and ``--from FILE`` (print the table
    of such a file instead of measuring): the options ``json_file`` and ``saved``."""
    command = click.option(
        "--from",
        "saved",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        help="Print the table of a --json file (as committed under results/) instead.",
    )(command)
    return click.option(
        "--json", "json_file", type=click.Path(dir_okay=False, path_type=Path), help="Also write the figures."
    )(command)


@experiment.command("franka-faults")
@click.option(
    "--work", type=DIRECTORY, default=Path("runs/franka_faults"), show_default=True, help="Emptied, then used."
)
@click.option(
    "--trials",
    type=click.IntRange(min=1),
    default=_default_of(run_franka_faults, "trials"),
    show_default=True,
    help="Cycling through the faults.",
)
@click.option("--seed", type=click.IntRange(min=0), default=_default_of(run_franka_faults, "seed"), show_default=True)
@_saved_figures_options
def franka_faults_command(work: Path, trials: int, seed: int, json_file: Path | None, saved: Path | None) -> None:
    """Faults in robot jobs on franky-sim with the Franka driver (the abort key, the server killed mid-episode
    or while collecting): does each end in a one-line error, and does the job resume to its whole budget?
    Needs ``pip install 'cfpred[franky-sim]'`` (``make test`` installs it)."""
    import json

    from cfpred.experiments.franka_faults import report
    from cfpred.files import write_json

    if saved is not None:
        click.echo(report(json.loads(saved.read_text())["rows"]))
        return
    rows = run_franka_faults(work, trials, seed)
    click.echo(report(rows))
    if json_file is not None:
        write_json(json_file, {"trials": trials, "seed": seed, "rows": rows})


@experiment.command("horizon-probe")
@click.argument("runs", nargs=-1, type=_EXISTING_DIR)
@click.option(
    "--episodes",
    type=click.IntRange(min=1),
    default=_default_of(probe_horizons, "episodes"),
    show_default=True,
    help="Seeded episodes per condition (the same seeds for each).",
)
@click.option("--seed", type=click.IntRange(min=0), default=_default_of(probe_horizons, "seed"), show_default=True)
@_saved_figures_options
def horizon_probe_command(
    runs: tuple[Path, ...], episodes: int, seed: int, json_file: Path | None, saved: Path | None
) -> None:
    """Which horizons finished psi policies read: each run's deterministic success with each discount's six
    predictions held at their mean over the states the policy met, episode for episode against nothing held."""
    import json

    from cfpred.experiments.horizons import report
    from cfpred.files import write_json
    from cfpred.threads import use_available_cores

    if saved is not None:
        click.echo(report(json.loads(saved.read_text())["probes"]))
        return
    if not runs:
        raise click.UsageError("name one or more finished psi runs, or --from a saved report")
    use_available_cores()
    try:
        probes = [probe_horizons(run, episodes, seed) for run in runs]
    except (FileNotFoundError, ValueError) as error:
        raise click.ClickException(str(error)) from error
    click.echo(report(probes))
    if json_file is not None:
        write_json(json_file, {"probes": probes})


@experiment.command("gvf-seeds")
@click.argument("directory", type=_EXISTING_DIR)
@click.option(
    "--states",
    default="heldout",
    show_default=True,
    help="Which scores: DIR/seed_*/STATES.json (heldout: the dataset's held-out states; or a policy's, named so).",
)
@click.option("--components", type=float, default=None, help="Also R^2 per pose component at this gamma.")
@click.option(
    "--online",
    "online_roots",
    multiple=True,
    type=_EXISTING_DIR,
    help="Also each GVF's figures beside its online runs: a learning-benchmark root (ROOT/offline_S/seed_P) "
    "named by the arm its runs read; repeatable.",
)
def gvf_seeds_command(directory: Path, states: str, components: float | None, online_roots: tuple[Path, ...]) -> None:
    """psi across offline stages: R^2 per gamma of each dataset seed's GVFs on one set of states (its own held-out
    states, or a policy's), the mean over seeds and the Monte-Carlo targets' noise ceiling, from
    DIR/seed_*/STATES.json (eval-gvf --json); with --online, whether those figures rank the GVFs' online runs."""
    from cfpred.experiments.gvf_seeds import components_table, load_seeds, outcomes_table, seeds_table

    try:
        rows = load_seeds(directory, states)
        click.echo(seeds_table(rows))
        if components is not None:
            click.echo(components_table(rows, components))
        if online_roots:
            click.echo(outcomes_table(rows, list(online_roots)))
    except (FileNotFoundError, ValueError) as error:
        raise click.ClickException(str(error)) from error


@experiment.command("gvf-precision")
@click.argument("gvf_dir", type=_EXISTING_DIR)
@click.argument("dataset_dir", type=_EXISTING_DIR)
def gvf_precision_command(gvf_dir: Path, dataset_dir: Path) -> None:
    """The GVF's gamma = 0 position error by distance to the target, on 3,000 dataset transitions."""
    from cfpred.experiments.precision import position_error_by_distance, report

    click.echo("GVF position error (gamma = 0 outputs vs the logged next relative pose), 3,000 dataset transitions")
    click.echo(report(position_error_by_distance(gvf_dir, dataset_dir)))


@experiment.command("reward-scale")
@click.argument("gvf_dir", type=_EXISTING_DIR)
@click.argument("dataset_dir", type=_EXISTING_DIR)
def reward_scale_command(gvf_dir: Path, dataset_dir: Path) -> None:
    """The auxiliary reward's lambda sweep on a dataset's transitions."""
    from cfpred.experiments.reward_scale import report, sweep

    click.echo(report(sweep(gvf_dir, dataset_dir)))


@experiment.command("protocol")
@click.option("--out", type=DIRECTORY, default=Path("runs/protocol"), show_default=True)
@click.option("--profile", type=click.Choice(list(PROFILES)), default="paper", show_default=True, help="Stage sizes.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@config_option("--steps", ProtocolJob, "policy_steps", click.IntRange(min=1))
@config_option("--policy-seed", ProtocolJob, "policy_seed", click.IntRange(min=0))
@config_option("--trials", ProtocolJob, "trials", click.IntRange(min=1))
@config_option("--torque-noise-std", ProtocolJob, "torque_noise_std", click.FloatRange(min=0))
@config_option("--torque-bias", ProtocolJob, "torque_bias", float)
@config_option("--torque-thresholds", ProtocolJob, "torque_thresholds", TORQUE_THRESHOLDS)
@config_option("--success-frames", ProtocolJob, "success_frames", click.IntRange(min=1))
@config_option("--slot-shift", ProtocolJob, "slot_shift", click.FloatRange(0.0, MAX_SLOT_SHIFT))
@config_option("--label-rounds", ProtocolJob, "label_rounds", click.IntRange(min=0))
@config_option("--label-episodes", ProtocolJob, "label_episodes", click.IntRange(min=1))
@config_option("--label-fraction", ProtocolJob, "label_fraction", click.FloatRange(0, 1, max_open=True))
@config_option(
    "--label-depth",
    ProtocolJob,
    "label_depth",
    click.FloatRange(SUCCESS_DEPTH, SceneConfig.hole_depth, max_open=True),
)
@config_option("--drawn-grasps/--taught-grasps", ProtocolJob, "drawn_grasps", bool)
@config_option("--offline-slot-shift", ProtocolJob, "offline_slot_shift", click.FloatRange(0.0, MAX_SLOT_SHIFT))
@config_option("--gvf-joints/--no-gvf-joints", ProtocolJob, "gvf_reads_joints", bool)
@config_option("--gripper-grasps/--placed-grasps", ProtocolJob, "gripper_grasps", bool)
@config_option("--pair-runs", ProtocolJob, "pair_runs", click.Choice(PAIR_RUNS))
@config_option("--target-entropy", ProtocolJob, "target_entropy", float)
@config_option("--stop-penalty", ProtocolJob, "stop_penalty", click.FloatRange(min=0))
@config_option("--review-below", ProtocolJob, "review_below", click.FloatRange(0.5, 1.0, min_open=True))
@config_option("--kept-policy", ProtocolJob, "kept_policy", click.Choice(KEPT_POLICIES))
@config_option("--results", ProtocolJob, "results", DIRECTORY)
def protocol_command(out: Path, profile: str, seed: int, **settings: Any) -> None:
    """The paper's real-world protocol on the simulated workcell, end to end, resumable; ends with its table."""
    from cfpred.data import DatasetError
    from cfpred.experiments.protocol import run_protocol
    from cfpred.experiments.protocol_report import protocol_table
    from cfpred.gvf import GVFModelError
    from cfpred.threads import use_available_cores

    use_available_cores()
    try:
        job = ProtocolJob(out=out, profile=PROFILES[profile], seed=seed, **settings)
        click.echo(protocol_table(run_protocol(job)))
    except (DatasetError, GVFModelError, ValueError) as error:
        raise click.UsageError(str(error)) from error


@experiment.command("slot-following")
@click.option(
    "--run",
    "runs",
    multiple=True,
    type=_EXISTING_DIR,
    help="A protocol directory (its gvf/ and target.json); repeatable. Its figures go to RESULTS/NAME.json.",
)
@click.option("--results", type=DIRECTORY, default=Path("results/slot_following"), show_default=True)
@click.option("--episodes", type=click.IntRange(min=1), default=12, show_default=True, help="PBVS episodes per run.")
@click.option("--shift", type=click.FloatRange(0, 0.05, min_open=True), default=0.01, show_default=True, help="m.")
def slot_following_command(runs: tuple[Path, ...], results: Path, episodes: int, shift: float) -> None:
    """How far each GVF's psi follows a slot moved by SHIFT at fixed joints (1: with it, 0: not at all), on
    PBVS states of the simulated workcell; then the table of every run saved in RESULTS."""
    from cfpred.experiments.slot_following import follow_ratios, report
    from cfpred.files import write_json
    from cfpred.gvf import GVFModelError
    from cfpred.robot.target import TargetError

    results.mkdir(parents=True, exist_ok=True)
    for run in runs:
        try:
            write_json(results / f"{run.name}.json", follow_ratios(run, episodes, shift))
        except (GVFModelError, TargetError, ValueError) as error:
            raise click.UsageError(f"--run {run}: {error}") from error
    saved = sorted(results.glob("*.json"))
    if not saved:
        raise click.UsageError(f"no figures in {results}: measure a run with --run DIR")
    click.echo(report(saved))


@experiment.command("grasp-study")
@click.option("--draws", type=click.IntRange(min=1), default=200, show_default=True, help="Pegs fed and grasped.")
@click.option("--seed", type=int, default=0, show_default=True)
def grasp_study_command(draws: int, seed: int) -> None:
    """What the simulated workcell's fingers do to the pegs it feeds them: the held grasp against the drawn
    one, what of the peg's pose a layout cannot hold, and the time a grasp takes."""
    from cfpred.experiments.grasp_study import grasp_study, grasp_study_table

    click.echo(grasp_study_table(grasp_study(draws, seed)))


@experiment.command("protocol-report")
@click.option("--results", type=DIRECTORY, default=Path("results/protocol"), show_default=True)
@click.option("--runs", "names_text", default=None, help="Comma-separated run names to show (default: all).")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Fig. 6 as a PNG here.")
@click.option(
    "--targets", is_flag=True, help="Only the protocol's open targets: each run's figure, met or not, on how many."
)
def protocol_report_command(results: Path, names_text: str | None, plot: Path | None, targets: bool) -> None:
    """The archived protocol runs (``protocol --results``) side by side: one column each."""
    from cfpred.experiments.protocol_report import plot_training, protocol_report, protocol_targets_report

    names = None if names_text is None else [name.strip() for name in names_text.split(",") if name.strip()]
    try:
        click.echo(protocol_targets_report(results, names) if targets else protocol_report(results, names))
        if plot is not None:
            plot_training(results, plot, names)
    except (FileNotFoundError, ValueError) as error:
        raise click.UsageError(str(error)) from error


@experiment.command("psi-diagnosis")
@click.option("--model", "model_dir", type=_EXISTING_DIR, help="A GVF model (with --dataset).")
@click.option("--dataset", "dataset_dir", type=_EXISTING_DIR, help="The dataset the model learned from.")
@click.option(
    "--from",
    "saved",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Print the table of a saved report (--json's last line, as committed under results/) instead.",
)
@monte_carlo_options
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the figures.")
def psi_diagnosis_command(
    model_dir: Path | None,
    dataset_dir: Path | None,
    saved: Path | None,
    states: int,
    rollouts: int,
    horizon: int,
    seed: int,
    as_json: bool,
) -> None:
    """Where a GVF's error lies: R^2 per gamma on held-out states and on each controller's training states,
    and the share of the error on states whose previous action lies outside the random controller's box."""
    import json

    from cfpred.experiments.psi_diagnosis import diagnose, diagnosis_table

    if saved is not None:
        report = json.loads(saved.read_text())
    elif model_dir is not None and dataset_dir is not None:
        report = diagnose(model_dir, dataset_dir, states, rollouts, horizon, seed)
    else:
        raise click.UsageError("give --model and --dataset, or --from a saved report")
    click.echo(diagnosis_table(report))
    if as_json:
        click.echo(json.dumps(report))
