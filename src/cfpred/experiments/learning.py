"""The learning benchmark (a profile's online stage for several policy seeds on one or more offline stages),
and the insertions of any train-policy run per window of online steps.

Offline stage ``O`` is the dataset and GVF of ``pipeline --profile P --seed O`` in ``OUT/offline_O`` (built if
missing, resumed if interrupted); the online stage then runs once per policy seed in
``OUT/offline_O/seed_S/policy``, and ``OUT/success_rate.png`` draws every run's curve. Per run it prints
the online steps to 50 %, 80 % and 90 % success (last 100 episodes), the final rate, the deterministic
evaluation and the wall time. :func:`sweep_report` tabulates a sweep of configurations over seeds.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from cfpred.experiments.pipeline import (
    PROFILES,
    PipelineProfile,
    dataset_stage,
    gvf_stage,
    plot_success_curves,
    policy_stage,
    profile_policy_config,
    run_title,
)
from cfpred.rl.run_dir import EPISODES_FILE, EpisodeRow, read_episodes
from cfpred.tables import format_table


def learning_profile(
    profile_name: str = "paper",
    algo: str | None = None,
    gvf_image_shift: int | None = None,
    handover_fraction: float | None = None,
    psi_gammas: tuple[float, ...] | None = None,
    policy_steps: int | None = None,
    handover_within_budget: bool = False,
) -> PipelineProfile:
    """The named profile with one change to compare on it: ``algo`` replaces its learner
    (``PolicyTrainConfig.algo``), ``gvf_image_shift`` its GVF training's augmentation
    (``GVFTrainConfig.image_shift``), ``handover_fraction`` its offline mix (the profile's ``runs``,
    400 as in the paper, that fraction of them PBVS handing over to the random controller, instead of a
    transition budget; with ``handover_within_budget`` the profile's transition budget is kept and that
    fraction of its episodes hand over within it, ``CollectionConfig.transitions_per_controller``),
    ``psi_gammas`` the horizons of psi in the policy's state
    (``PolicyTrainConfig.psi_gammas``; the offline stage is unchanged) and ``policy_steps`` the online
    steps per run."""
    profile = PROFILES[profile_name]
    policy = {
        **profile.policy,
        **({} if algo is None else {"algo": algo}),
        **({} if psi_gammas is None else {"psi_gammas": psi_gammas}),
        **({} if policy_steps is None else {"steps": policy_steps}),
    }
    gvf = profile.gvf if gvf_image_shift is None else dataclasses.replace(profile.gvf, image_shift=gvf_image_shift)
    collection = profile.collection
    if handover_within_budget and (handover_fraction is None or not collection.by_transitions):
        raise ValueError(
            f"handing over within the transition budget needs a handover fraction and a profile with a budget "
            f"(the paper profile); got {handover_fraction} on the {profile_name} profile"
        )
    if handover_fraction is not None:
        budget = collection.transitions_per_controller if handover_within_budget else 0
        collection = dataclasses.replace(
            collection, transitions_per_controller=budget, handover_fraction=handover_fraction
        )
    return dataclasses.replace(profile, collection=collection, gvf=gvf, policy=policy)


def run_learning_benchmark(
    out: Path,
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4),
    profile_name: str = "paper",
    algo: str | None = None,
    gvf_image_shift: int | None = None,
    handover_fraction: float | None = None,
    psi_gammas: tuple[float, ...] | None = None,
    policy_steps: int | None = None,
    offline_seeds: tuple[int, ...] = (0,),
    handover_within_budget: bool = False,
) -> list[dict[str, Any]]:
    """Runs (or resumes) every seed of :func:`learning_profile` on every offline stage; returns one summary
    per run, with its ``offline_seed`` and ``seed``.

    Offline stage ``O`` is ``pipeline --profile P --seed O``'s dataset and GVF, in ``OUT/offline_O``; policy
    seed ``S`` on it trains in ``OUT/offline_O/seed_S/policy``. Stages run one after another, each with all
    its seeds, so an interrupted benchmark resumes where it stopped.
    """
    profile = learning_profile(
        profile_name, algo, gvf_image_shift, handover_fraction, psi_gammas, policy_steps, handover_within_budget
    )
    results, curves = [], {}
    for offline_seed in offline_seeds:
        offline = Path(out) / f"offline_{offline_seed}"
        dataset = dataset_stage(offline, profile, seed=offline_seed)
        gvf_stage(offline, dataset, profile, seed=offline_seed)
        resampling = stage_resampling(offline / "gvf" / "config.json")
        for seed in seeds:
            run_dir = offline / f"seed_{seed}" / "policy"
            summary = policy_stage(run_dir, offline / "gvf", offline / "dataset", profile, seed)
            results.append({"offline_seed": offline_seed, "seed": seed, "resampling": resampling, **summary})
            curves[f"offline {offline_seed}, seed {seed}"] = run_dir
    first = Path(out) / f"offline_{offline_seeds[0]}"
    first_config = profile_policy_config(profile, first / "gvf", first / "dataset", seed=0)
    plot_success_curves(
        curves,
        Path(out) / "success_rate.png",
        f"{run_title(dataclasses.asdict(first_config))}, {profile_name} profile",
    )
    return results


RUN_COLUMNS = (
    "steps to 50 %",
    "steps to 80 %",
    "steps to 90 %",
    "final rate (last 100)",
    "deterministic eval",
    "steps",
    "wall (min)",
)
"""The columns of one run's figures in the benchmark and sweep tables (:func:`run_cells`)."""


def _optional(value: Any) -> str:
    return "-" if value is None else str(value)


def run_cells(summary: dict[str, Any]) -> list[Any]:
    """A run's ``summary.json`` as the cells of :data:`RUN_COLUMNS` ("-" where a figure is missing or unreached)."""
    wall = summary.get("wall_seconds")
    return [
        _optional(summary["steps_to_50"]),
        _optional(summary["steps_to_80"]),
        _optional(summary.get("steps_to_90")),
        summary["final_success_rate_100"],
        _optional(summary.get("final_eval_success_rate")),
        summary["steps"],
        _optional(None if wall is None else round(wall / 60, 1)),
    ]


def offline_share(results: list[dict[str, Any]], key: str = "final_success_rate_100") -> float | None:
    """The offline stage's share of the variance of ``key`` over runs: the between-stage component of a
    one-way random-effects analysis of variance, over the between- and within-stage components together.

    The within-stage variance is the policy seeds' on one stage; the between-stage component is what the
    stages' means spread beyond it (method-of-moments estimate, clipped at 0). None without 2 or more
    stages of 2 or more runs each, or without any variance; unbalanced stages use their mean size.
    """
    import statistics

    groups: dict[int, list[float]] = {}
    for result in results:
        groups.setdefault(result.get("offline_seed", 0), []).append(float(result[key]))
    if len(groups) < 2 or min(len(values) for values in groups.values()) < 2:
        return None
    within = statistics.fmean(statistics.variance(values) for values in groups.values())
    size = statistics.fmean(len(values) for values in groups.values())
    between = max(0.0, statistics.variance([statistics.fmean(v) for v in groups.values()]) - within / size)
    return None if between + within == 0 else between / (between + within)


def _ess_text(resampling: dict[str, Any] | None) -> str:
    """The stage's effective sample size of the resampling, as a share of its transitions ("-": unknown)."""
    return "-" if resampling is None else f"{100 * resampling['effective_sample_size']:.2f} %"


TARGET_STEPS = 25_000
"""Online steps within which issue 27's target asks every run to reach 90 %: the reports' default count."""


def report(results: list[dict[str, Any]], threshold: float = 0.9, within: int = TARGET_STEPS) -> str:
    """The per-run table (offline stage with its GVF's resampling ESS, policy seed), the count of runs whose
    last 100 episodes reach ``threshold`` within ``within`` steps and, with several stages, the offline
    stage's share of the final rate's variance (:func:`offline_share`)."""
    rows = [[r.get("offline_seed", 0), _ess_text(r.get("resampling")), r["seed"], *run_cells(r)] for r in results]
    key = f"steps_to_{round(threshold * 100)}"
    reached = sum(r.get(key) is not None and r[key] <= within for r in results)
    lines = [
        format_table(["offline stage", "its resampling ESS", "seed", *RUN_COLUMNS], rows),
        f"runs reaching {threshold:.0%} within {within:,} steps: {reached} of {len(results)}",
    ]
    share = offline_share(results)
    if share is not None:
        lines.append(f"the offline stage's share of the final rate's variance: {share:.0%}")
    return "\n".join(lines)


STAGE_GVF_CONFIG = "gvf_config.json"
"""A committed offline stage's GVF config (``ROOT/offline_O/gvf_config.json``: its resampling figures)."""


def stage_resampling(gvf_config: Path) -> dict[str, Any] | None:
    """The resampling figures of a GVF's ``config.json`` (None where it has none, or no file)."""
    return json.loads(gvf_config.read_text()).get("resampling") if gvf_config.is_file() else None


def stage_summaries(root: Path) -> list[dict[str, Any]]:
    """The summaries of a benchmark laid out as ``ROOT/offline_O/seed_S/summary.json`` (the committed form of
    :func:`run_learning_benchmark`'s runs), each with its ``offline_seed``, ``seed`` and its stage's
    ``resampling`` (from ``ROOT/offline_O/gvf_config.json`` where committed), in that order.

    Raises:
        FileNotFoundError: ``root`` holds no such summary.
    """
    results = []
    for summary_file in Path(root).glob("offline_*/seed_*/summary.json"):
        stage, seed = summary_file.parent.parent.name, summary_file.parent.name
        offline_seed, policy_seed = int(stage.removeprefix("offline_")), int(seed.removeprefix("seed_"))
        resampling = stage_resampling(summary_file.parent.parent / STAGE_GVF_CONFIG)
        summary = json.loads(summary_file.read_text())
        results.append({"offline_seed": offline_seed, "seed": policy_seed, "resampling": resampling, **summary})
    if not results:
        raise FileNotFoundError(f"{root} holds no offline_O/seed_S/summary.json")
    return sorted(results, key=lambda r: (r["offline_seed"], r["seed"]))


PAIRED_LEVELS = (50, 80, 90)
"""The success levels (%) the paired comparison counts and takes medians of."""


def _median_steps(results: list[dict[str, Any]], level: int) -> str:
    """The median steps to ``level`` % over runs, a run that never reached it counting as never ("-")."""
    import statistics

    steps = [r[f"steps_to_{level}"] for r in results]
    median = statistics.median(float("inf") if s is None else s for s in steps)
    return "-" if median == float("inf") else f"{median:,.0f}"


def paired_report(first: Path, second: Path, within: int = TARGET_STEPS, seed: int = 0) -> str:
    """Two arms of the learning benchmark on the same offline stages and policy seeds, each root laid out as
    :func:`stage_summaries` reads it (``ROOT/offline_O/seed_S``): per arm its runs reaching 50 / 80 / 90 %
    within ``within`` steps, the median steps to each and the mean final rate; then the final rate's paired
    difference (second - first, run by run) with rliable's bootstrap interval over the pairs, and the share
    of pairs in which the second arm ends higher.

    Raises:
        FileNotFoundError: a root holds no summaries, or the two share no (stage, seed) pair.
    """
    import statistics

    import numpy as np

    from cfpred.experiments.intervals import mean_and_iqm

    arms = {
        Path(root).name: {(r["offline_seed"], r["seed"]): r for r in stage_summaries(root)} for root in (first, second)
    }
    (name_a, runs_a), (name_b, runs_b) = arms.items()
    pairs = sorted(set(runs_a) & set(runs_b))
    if not pairs:
        raise FileNotFoundError(f"{first} and {second} share no offline_O/seed_S run")
    rows = []
    for name, runs in ((name_a, runs_a), (name_b, runs_b)):
        results = [runs[pair] for pair in pairs]
        reached = [
            sum(r[f"steps_to_{level}"] is not None and r[f"steps_to_{level}"] <= within for r in results)
            for level in PAIRED_LEVELS
        ]
        medians = [_median_steps(results, level) for level in PAIRED_LEVELS]
        final = statistics.fmean(r["final_success_rate_100"] for r in results)
        rows.append([name, len(results), *reached, *medians, round(final, 3)])
    header = [
        "arm",
        "runs",
        *(f"reach {level} % by {within // 1000}k" for level in PAIRED_LEVELS),
        *(f"median steps to {level} %" for level in PAIRED_LEVELS),
        "mean final rate",
    ]
    differences = [runs_b[p]["final_success_rate_100"] - runs_a[p]["final_success_rate_100"] for p in pairs]
    estimate = mean_and_iqm(np.array(differences), seed, f"paired {name_b} - {name_a}")["mean"]
    stages = ", ".join(str(stage) for stage in sorted({stage for stage, _ in pairs}))
    summary = (
        f"final rate, {name_b} - {name_a}, paired over {len(pairs)} runs on offline stages {stages}: "
        f"{estimate.text(3)} (95 % bootstrap over the pairs); {name_b} higher in "
        f"{sum(d > 0 for d in differences)} of {len(pairs)}"
    )
    return format_table(header, rows) + "\n" + summary


def sweep_report(root: Path) -> str:
    """One row per run of a sweep laid out as ``ROOT/CONFIG/seed_S/summary.json``; configs in the order of
    their median steps to 80 % over their seeds (a seed that never reached 80 % counts as never)."""
    import statistics

    runs: dict[str, list[dict[str, Any]]] = {}
    for summary_file in sorted(Path(root).glob("*/seed_*/summary.json")):
        config_name, seed = summary_file.parent.parent.name, int(summary_file.parent.name.removeprefix("seed_"))
        runs.setdefault(config_name, []).append({"seed": seed, **json.loads(summary_file.read_text())})
    if not runs:
        raise FileNotFoundError(f"{root} holds no CONFIG/seed_S/summary.json")

    def median_steps_to_80(results: list[dict[str, Any]]) -> float:
        return statistics.median(r["steps_to_80"] if r["steps_to_80"] is not None else float("inf") for r in results)

    rows = [
        [name, r["seed"], *run_cells(r)]
        for name in sorted(runs, key=lambda n: (median_steps_to_80(runs[n]), n))
        for r in sorted(runs[name], key=lambda r: r["seed"])
    ]
    return format_table(["config", "seed", *RUN_COLUMNS], rows)


def insertions_per_window(episodes: list[EpisodeRow], window: int = 10_000) -> list[int]:
    """Successful episodes per ``window`` online steps: steps 1 to ``window`` are the first window, and so on.

    An episode counts in the window of its last step; the list runs to the window of the last episode.

    Raises:
        ValueError: ``window`` is below 1.
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    counts = [0] * ((episodes[-1].step - 1) // window + 1 if episodes else 0)
    for episode in episodes:
        if episode.success:
            counts[(episode.step - 1) // window] += 1
    return counts


def window_report(run_dirs: list[Path], window: int = 10_000) -> str:
    """One row per run: insertions per window, in all, the episodes and the final rate of the last 100.

    Raises:
        FileNotFoundError: a directory holds no ``episodes.csv``.
    """
    rows = []
    for run_dir in run_dirs:
        if not (Path(run_dir) / EPISODES_FILE).is_file():
            raise FileNotFoundError(f"{Path(run_dir) / EPISODES_FILE} does not exist: not a train-policy run directory")
        episodes = read_episodes(run_dir)
        counts = insertions_per_window(episodes, window)
        final = episodes[-1].success_rate_100 if episodes else "-"
        rows.append([str(run_dir), ", ".join(map(str, counts)), sum(counts), len(episodes), final])
    return format_table(
        ["run", f"insertions per {window:,} steps", "insertions", "episodes", "final rate (last 100)"], rows
    )
