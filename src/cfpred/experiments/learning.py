"""The learning benchmark: the paper profile's online stage for several seeds on one offline stage.

The dataset and the GVF are those of ``pipeline --profile paper --seed 0`` in ``OUT/offline`` (built if
missing, resumed if interrupted); SAC then runs once per seed in ``OUT/seed_S/policy``, and
``OUT/success_rate.png`` draws every seed's curve. Per seed it prints
the online steps to 50 % and 80 % success (last 100 episodes) and the final rate. Target of the issue:
80 % within 200k online steps on at least 2 of 3 seeds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cfpred.bench.table import format_table
from cfpred.experiments.pipeline import PROFILES, dataset_stage, gvf_stage, plot_success_curves, policy_stage


def run_learning_benchmark(out: Path, seeds: tuple[int, ...] = (0, 1, 2), profile_name: str = "paper") -> list[dict[str, Any]]:
    """Runs (or resumes) every seed; returns one summary per seed."""
    profile = PROFILES[profile_name]
    offline = Path(out) / "offline"
    dataset = dataset_stage(offline, profile, seed=0)
    gvf_stage(offline, dataset, profile, seed=0)
    results = [{"seed": seed, **policy_stage(Path(out) / f"seed_{seed}" / "policy", offline / "gvf", profile, seed)}
               for seed in seeds]
    plot_success_curves({f"seed {seed}": Path(out) / f"seed_{seed}" / "policy" for seed in seeds},
                        Path(out) / "success_rate.png", f"SAC on [psi, F], {profile_name} profile")
    return results


def report(results: list[dict[str, Any]]) -> str:
    """The per-seed table and the count of seeds reaching 80 %."""
    rows = [[r["seed"], str(r["steps_to_50"]), str(r["steps_to_80"]), r["final_success_rate_100"], r["steps"]]
            for r in results]
    reached = sum(r["steps_to_80"] is not None and r["steps_to_80"] <= 200_000 for r in results)
    return (format_table(["seed", "steps to 50 %", "steps to 80 %", "final rate (last 100)", "steps"], rows)
            + f"\nseeds reaching 80 % within 200k steps: {reached} of {len(results)}")
