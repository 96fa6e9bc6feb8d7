"""The learning benchmark (the paper profile's online stage for several seeds on one offline stage), and
the insertions of any train-policy run per window of online steps.

The dataset and the GVF are those of ``pipeline --profile paper --seed 0`` in ``OUT/offline`` (built if
missing, resumed if interrupted); SAC then runs once per seed in ``OUT/seed_S/policy``, and
``OUT/success_rate.png`` draws every seed's curve. Per seed it prints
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
) -> PipelineProfile:
    """The named profile with one change to compare on it: ``algo`` replaces its learner
    (``PolicyTrainConfig.algo``), ``gvf_image_shift`` its GVF training's augmentation
    (``GVFTrainConfig.image_shift``), ``handover_fraction`` its offline mix (the profile's ``runs``,
    400 as in the paper, that fraction of them PBVS handing over to the random controller, instead of a
    transition budget), ``psi_gammas`` the horizons of psi in the policy's state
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
    if handover_fraction is not None:
        collection = dataclasses.replace(collection, transitions_per_controller=0, handover_fraction=handover_fraction)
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
) -> list[dict[str, Any]]:
    """Runs (or resumes) every seed of :func:`learning_profile`; returns one summary per seed."""
    profile = learning_profile(profile_name, algo, gvf_image_shift, handover_fraction, psi_gammas, policy_steps)
    offline = Path(out) / "offline"
    dataset = dataset_stage(offline, profile, seed=0)
    gvf_stage(offline, dataset, profile, seed=0)
    results = [
        {
            "seed": seed,
            **policy_stage(Path(out) / f"seed_{seed}" / "policy", offline / "gvf", offline / "dataset", profile, seed),
        }
        for seed in seeds
    ]
    first_config = profile_policy_config(profile, offline / "gvf", offline / "dataset", seed=0)
    plot_success_curves(
        {f"seed {seed}": Path(out) / f"seed_{seed}" / "policy" for seed in seeds},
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


def report(results: list[dict[str, Any]], threshold: float = 0.9, within: int = 100_000) -> str:
    """The per-seed table and the count of seeds whose last 100 episodes reach ``threshold`` within ``within``."""
    rows = [[r["seed"], *run_cells(r)] for r in results]
    key = f"steps_to_{round(threshold * 100)}"
    reached = sum(r.get(key) is not None and r[key] <= within for r in results)
    return (
        format_table(["seed", *RUN_COLUMNS], rows)
        + f"\nseeds reaching {threshold:.0%} within {within:,} steps: {reached} of {len(results)}"
    )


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
