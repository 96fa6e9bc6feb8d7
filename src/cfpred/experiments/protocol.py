"""``cfpred experiment protocol``: the paper's real-world protocol, end to end, on the simulated workcell.

Stages, each skipped when done and resumed when interrupted (``OUT/...``), in the order a user of a real
arm takes them:

1. ``target.json``: the taught target (the workcell hand-guides the arm to it);
2. ``dataset``: the profile's offline PBVS and random runs through the real robot's env
   (``cfpred robot collect``): the slot where the target was taught (the paper trains with it fixed),
   kinematic success labels, the safety monitor, no simulator state;
3. ``gvf``: the GVFs on it;
4. ``classifiers``: two success classifiers (``cfpred train-success-classifier``) and their held-out error
   rates;
5. ``policy``: online RL on the real robot's env (``train-policy --robot simulated``): success from the
   classifier pair, the grasp nominal until the last 100 episodes reach 84 % and then drawn per episode,
   torque noise and bias on F_t, the safety monitor;
6. the Fig. 7 scenarios on that policy (``cfpred evaluate-scenarios``).

It ends with one table (``OUT/protocol.json``): robot hours to 84 % beside the paper's 6.8, the final rate
(as the classifier pair called it, and by the simulator's ground truth), the classifier pair's error rates,
and the scenarios' rates. With ``results``, the run's small files are copied there
(:data:`ARCHIVED_FILES`), and ``cfpred experiment protocol-report`` sets the archived runs side by side.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

from cfpred.experiments.pipeline import PipelineProfile, dataset_stage, gvf_stage, profile_policy_config
from cfpred.files import atomic_path, directory_lock, write_json
from cfpred.tables import format_table, rate_text

GRASP_SCHEDULE = 0.84
"""The success rate at which the paper starts to randomise the grasp (Sec. V-B: "when the success rate
reached 84% after 6.8 hrs of training")."""
PAPER_ROBOT_HOURS_TO_84 = 6.8
"""The paper's robot time to that rate (the same sentence)."""
TORQUE_NOISE_STD = 0.3
"""Nm of white noise on F_t: cfpred's guess at a Franka's tau_ext_hat_filtered at rest (the paper gives none)."""
TORQUE_BIAS = 0.5
"""Nm of constant bias on F_t: the same kind of guess (the estimate's model error in free motion)."""
CLASSIFIER_STEPS = 5_000
"""Training steps of each success classifier."""
FIGURES_NAME = "protocol.json"
ARCHIVED_FILES = (
    "target.json",
    "classifiers/pair.json",
    "policy/config.json",
    "policy/episodes.csv",
    "policy/eval.csv",
    "policy/summary.json",
    FIGURES_NAME,
)
"""A finished protocol's small files (relative to its directory) that ``results`` keeps, its figures last so
that an archive holding them is whole."""


@dataclasses.dataclass(frozen=True)
class ProtocolJob:
    """One run of the protocol.

    Attributes:
        out: Its directory.
        profile: The pipeline profile whose sizes it takes (its slot is fixed here whatever it says).
        seed: Seed of every stage (of the offline ones only, with ``policy_seed``).
        policy_seed: Seed of the online stage when not ``seed``: another online run on the same offline
            stages (copy them into ``out`` first), to tell an online seed's luck from the setting's effect.
        policy_steps: Online steps (the profile's when None).
        classifier_steps: Training steps of each success classifier.
        trials: Trials per Fig. 7 scenario.
        torque_noise_std: Nm of noise on F_t.
        torque_bias: Nm of bias on F_t.
        torque_thresholds: The safety monitor's stop thresholds (Nm, 7); None: libfranka's example values.
        results: Where the finished run's small files are copied (:data:`ARCHIVED_FILES`); None: nowhere.
    """

    out: Path
    profile: PipelineProfile
    seed: int = 0
    policy_seed: int | None = None
    policy_steps: int | None = None
    classifier_steps: int = CLASSIFIER_STEPS
    trials: int = 20
    torque_noise_std: float = TORQUE_NOISE_STD
    torque_bias: float = TORQUE_BIAS
    torque_thresholds: tuple[float, ...] | None = None
    results: Path | None = None


def run_protocol(job: ProtocolJob) -> dict[str, Any]:
    """Runs (or resumes) every stage and returns the protocol's figures (also in ``OUT/protocol.json``).

    Raises:
        DatasetError, GVFModelError, ValueError: a stage's input is damaged or of another configuration.
        DirectoryLockedError: another process is running the protocol into ``OUT``.
    """
    with directory_lock(job.out):
        figures = _run_stages(job)
        if job.results is not None:
            archive_protocol(Path(job.out), Path(job.results))
        return figures


def archive_protocol(out: Path, results: Path) -> None:
    """Copies the small files of the finished protocol in ``out`` to ``results`` (:data:`ARCHIVED_FILES`)."""
    for name in ARCHIVED_FILES:
        (results / name).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(results / name) as staged:
            shutil.copyfile(out / name, staged)


def _run_stages(job: ProtocolJob) -> dict[str, Any]:
    """:func:`run_protocol`'s stages, under its lock."""
    from cfpred.data import CollectionConfig, DatasetError
    from cfpred.data.collection import collect_on_robot
    from cfpred.envs.constants import PEG_IN_HOLE_REAL_ID
    from cfpred.experiments.scenarios import evaluate_scenarios
    from cfpred.rl.train import train_policy
    from cfpred.robot.classifiers import FIGURES_FILE, train_success_classifiers
    from cfpred.robot.safety import SafetyLimits
    from cfpred.robot.target import TaughtTarget
    from cfpred.robot.workcell import SimulatedWorkcell

    out, profile = Path(job.out), dataclasses.replace(job.profile, randomize_slot=False)
    out.mkdir(parents=True, exist_ok=True)
    target = out / "target.json"
    if not target.is_file():
        workcell = SimulatedWorkcell(seed=job.seed)
        workcell.teach().save(target)
        workcell.close()
    safety = SafetyLimits.with_torque_thresholds(job.torque_thresholds)

    def collect_on_the_workcell(path: Path, config: CollectionConfig) -> None:
        workcell = SimulatedWorkcell(seed=job.seed)
        try:
            collect_on_robot(path, config, workcell, TaughtTarget.load(target), safety)
        finally:
            workcell.close()

    dataset = dataset_stage(out, profile, job.seed, collect_with=collect_on_the_workcell)
    if dataset.metadata.get("cfpred_env_id") != PEG_IN_HOLE_REAL_ID:
        raise DatasetError(
            f"{out / 'dataset'} was collected with the simulator's env (an older protocol's): remove it to collect "
            "it on the workcell"
        )
    gvf_stage(out, dataset, profile, job.seed)
    classifiers = out / "classifiers"
    if (classifiers / FIGURES_FILE).is_file():
        classifier_figures = json.loads((classifiers / FIGURES_FILE).read_text())
    else:
        classifier_figures = train_success_classifiers(
            dataset, classifiers, job.classifier_steps, (job.seed, job.seed + 1), str(out / "dataset")
        )
    policy = out / "policy"
    config = profile_policy_config(
        profile,
        out / "gvf",
        out / "dataset",
        job.seed if job.policy_seed is None else job.policy_seed,
        env_kwargs={},
        robot="simulated",
        target=str(target),
        success_classifiers=str(classifiers),
        torque_noise_std=job.torque_noise_std,
        torque_bias=job.torque_bias,
        torque_thresholds=job.torque_thresholds,
        grasp_schedule=GRASP_SCHEDULE,
        **({} if job.policy_steps is None else {"steps": job.policy_steps}),
    )
    if (policy / "summary.json").is_file():
        summary = json.loads((policy / "summary.json").read_text())
    else:
        summary = train_policy(config, policy, resume=(policy / "config.json").exists())
    scenarios = evaluate_scenarios(policy, job.trials, job.seed)
    figures = {
        "robot_hours_to_84": summary["robot_hours_to_84"],
        "robot_hours": summary["robot_hours"],
        "grasp_switch_step": summary["grasp_switch_step"],
        "final_success_rate_100": summary["final_success_rate_100"],
        "final_inserted_rate_100": summary.get("final_inserted_rate_100"),
        "steps": summary["steps"],
        "policy_seed": job.seed if job.policy_seed is None else job.policy_seed,
        "torque_noise_std": job.torque_noise_std,
        "torque_bias": job.torque_bias,
        "classifiers": classifier_figures,
        "scenarios": scenarios,
    }
    write_json(out / FIGURES_NAME, figures)
    return figures


def _two_decimals(rate: float | None) -> str:
    """A rate as the table prints it; ``n/a`` for one that a protocol run from before it was measured lacks."""
    return "n/a" if rate is None else f"{rate:.2f}"


def protocol_table(figures: dict[str, Any]) -> str:
    """The protocol's figures as one Markdown table: the run, the classifiers, the Fig. 7 scenarios."""
    return format_table(["figure", "value"], protocol_rows(figures))


def protocol_report(results: Path) -> str:
    """The archived protocol runs under ``results`` (each a directory with its ``protocol.json``) side by
    side, one column each, in name order.

    Raises:
        FileNotFoundError: no archived run under ``results``.
        ValueError: runs whose tables list other figures (other scenarios), which cannot share rows.
    """
    paths = sorted(Path(results).glob(f"*/{FIGURES_NAME}"))
    if not paths:
        raise FileNotFoundError(f"no archived protocol run (DIR/{FIGURES_NAME}) under {results}")
    columns = [protocol_rows(json.loads(path.read_text())) for path in paths]
    labels = [row[0] for row in columns[0]]
    for path, rows in zip(paths, columns):
        if [row[0] for row in rows] != labels:
            raise ValueError(f"{path.parent.name} lists other figures than {paths[0].parent.name}: compare them apart")
    names = [path.parent.name for path in paths]
    table = format_table(
        ["figure", *names], [[label, *(rows[i][1] for rows in columns)] for i, label in enumerate(labels)]
    )
    outcomes = [f"{path.parent.name}:\n{training_outcomes(path.parent / 'policy' / 'episodes.csv')}" for path in paths]
    return "\n\n".join([table, *outcomes])


def plot_training(results: Path, destination: Path) -> None:
    """Fig. 6 of the archived runs under ``results``: the success rate of the last 100 training episodes
    (as the pair called it, solid; the simulator's insertions, dotted) against robot hours, the schedule's
    84 % and each run's grasp switch marked.

    Raises:
        FileNotFoundError: no archived run under ``results``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cfpred.rl.train import SUCCESS_WINDOW

    runs = sorted(path.parent for path in Path(results).glob(f"*/{FIGURES_NAME}"))
    if not runs:
        raise FileNotFoundError(f"no archived protocol run (DIR/{FIGURES_NAME}) under {results}")
    figure, axes = plt.subplots(figsize=(8, 4.5))
    for index, run in enumerate(runs):
        with open(run / "policy" / "episodes.csv") as file:
            episodes = list(csv.DictReader(file))
        hours = [float(e["robot_seconds"]) / 3600 for e in episodes]
        colour = f"C{index}"
        axes.plot(hours, [float(e["success_rate_100"]) for e in episodes], color=colour, label=run.name)
        inserted = [e["inserted"] == "True" for e in episodes]
        window = [sum(inserted[max(0, i + 1 - SUCCESS_WINDOW) : i + 1]) / SUCCESS_WINDOW for i in range(len(inserted))]
        axes.plot(hours, window, color=colour, linestyle=":")
        switch = next((h for h, e in zip(hours, episodes) if e["grasp_randomized"] == "True"), None)
        if switch is not None:
            axes.axvline(switch, color=colour, linestyle="--", linewidth=1)
    axes.axhline(GRASP_SCHEDULE, color="grey", linewidth=0.8)
    axes.text(0, GRASP_SCHEDULE + 0.01, "the grasp changes from here (dashed: when it did)", fontsize=7)
    axes.set(
        xlabel="robot hours",
        ylabel="success rate of the last 100 episodes",
        ylim=(0, 1),
        title="the protocol's training (solid: the pair's calls; dotted: the simulator's insertions)",
    )
    axes.legend(fontsize=8)
    figure.tight_layout()
    destination.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(destination) as staged:
        figure.savefig(staged, dpi=120, format="png")
    plt.close(figure)


def training_outcomes(episodes_csv: Path, window: int = 20_000) -> str:
    """How a protocol run's training episodes ended, per ``window`` online steps: the pair's calls of success,
    the simulator's insertions, where the two disagree, and the episodes that ended early without a call
    (a safety stop or a robot fault: the time limit is the other end).

    Raises:
        KeyError: a run without the ground truth (``inserted``: runs from before it was logged).
    """
    from cfpred.envs.constants import MAX_EPISODE_STEPS

    with open(episodes_csv) as file:
        episodes = list(csv.DictReader(file))
    rows = []
    for start in range(0, int(episodes[-1]["step"]) if episodes else 0, window):
        chunk = [e for e in episodes if start < int(e["step"]) <= start + window]
        called = [e["success"] == "True" for e in chunk]
        inserted = [e["inserted"] == "True" for e in chunk]
        early = [int(e["length"]) < MAX_EPISODE_STEPS and not c for e, c in zip(chunk, called)]
        rows.append(
            [
                f"{start // 1000}k to {(start + window) // 1000}k",
                len(chunk),
                sum(called),
                sum(inserted),
                sum(c and not i for c, i in zip(called, inserted)),
                sum(i and not c for c, i in zip(called, inserted)),
                sum(early),
            ]
        )
    headers = ["online steps", "episodes", "called success", "inserted", "called, not inserted"]
    return format_table([*headers, "inserted, not called", "ended early, not called"], rows)


def protocol_rows(figures: dict[str, Any]) -> list[list[object]]:
    """The protocol table's rows: [figure, value]."""
    hours = figures["robot_hours_to_84"]
    pair = figures["classifiers"]["pair"]
    rows: list[list[object]] = [
        [f"robot hours to 84 % (the paper: {PAPER_ROBOT_HOURS_TO_84})", "not reached" if hours is None else hours],
        ["robot hours in all", f"{figures['robot_hours']:.2f}"],
        ["online steps", figures["steps"]],
        ["seed of the online stage", figures.get("policy_seed", "n/a")],
        [
            "torque noise and bias on F_t (Nm)",
            f"{figures.get('torque_noise_std', 'n/a')}, {figures.get('torque_bias', 'n/a')}",
        ],
        ["step at which the grasp began to change", figures["grasp_switch_step"] or "never"],
        [
            "final success rate (last 100 episodes, as the classifier pair called it)",
            f"{figures['final_success_rate_100']:.2f}",
        ],
        [
            "final insertion rate (last 100 episodes, the simulator's ground truth)",
            _two_decimals(figures.get("final_inserted_rate_100")),
        ],
        ["classifier pair: held-out accuracy", rate_text(pair["accuracy"])],
        ["classifier pair: held-out false-positive rate", rate_text(pair["false_positive_rate"])],
        ["classifier pair: held-out false-negative rate", rate_text(pair["false_negative_rate"])],
    ]
    rows += [
        [
            f"Fig. 7 {row['scenario']} ({row['trials']} trials)",
            f"{row['success_rate']:.2f} [{row['ci_low']:.2f}, {row['ci_high']:.2f}]"
            + (f", inserted {row['inserted_rate']:.2f}" if "inserted_rate" in row else ""),
        ]
        for row in figures["scenarios"]
    ]
    return rows
