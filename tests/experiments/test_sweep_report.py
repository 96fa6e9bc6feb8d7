"""The sweep and benchmark tables (read from summaries alone, ordered by median steps to 80 %), and the
profile a benchmark compares one change on."""

from __future__ import annotations

import collections
import dataclasses
import json
from pathlib import Path

import pytest

from cfpred.data import CollectionConfig
from cfpred.experiments.learning import learning_profile, offline_share, report, sweep_report
from cfpred.experiments.pipeline import PROFILES


def _summary(steps_to_80: int | None, final: float) -> dict:
    return {
        "steps_to_50": 10,
        "steps_to_80": steps_to_80,
        "steps_to_90": None,
        "final_success_rate_100": final,
        "final_eval_success_rate": 0.5,
        "steps": 100,
        "wall_seconds": 90.0,
    }


def test_sweep_rows_come_in_the_order_of_the_median_steps_to_80(tmp_path: Path) -> None:
    for config, seed, steps in [("slow", 0, 90), ("slow", 1, 95), ("fast", 0, 20), ("fast", 1, None), ("fast", 2, 30)]:
        run = tmp_path / config / f"seed_{seed}"
        run.mkdir(parents=True)
        (run / "summary.json").write_text(json.dumps(_summary(steps, 0.9)))
    lines = sweep_report(tmp_path).splitlines()
    assert [line.split("|")[1].strip() for line in lines[2:]] == ["fast"] * 3 + ["slow"] * 2
    assert lines[3].split("|")[4].strip() == "-" and lines[2].split("|")[-2].strip() == "1.5"  # never reached; minutes
    with pytest.raises(FileNotFoundError, match="holds no CONFIG/seed_S/summary.json"):
        sweep_report(tmp_path / "fast")


def test_the_benchmark_report_counts_the_seeds_that_reach_the_threshold_in_time() -> None:
    results = [
        {"seed": 0, **_summary(50, 0.9), "steps_to_90": 90_000},
        {"seed": 1, **_summary(50, 0.9), "steps_to_90": 120_000},
        {"seed": 2, **_summary(None, 0.1)},
    ]
    assert report(results, within=100_000).endswith("runs reaching 90% within 100,000 steps: 1 of 3")
    assert report(results).endswith("runs reaching 90% within 25,000 steps: 0 of 3")  # issue 27's target


def test_the_offline_stages_share_is_the_between_stage_variance_component() -> None:
    def runs(stage: int, finals: list[float]) -> list[dict]:
        return [{"offline_seed": stage, "seed": s, **_summary(None, final)} for s, final in enumerate(finals)]

    # Stage means 0.4 and 0.8 (variance 0.08), within-stage variance 0.02 over 2 seeds: 0.07 / (0.07 + 0.02).
    results = runs(0, [0.3, 0.5]) + runs(1, [0.7, 0.9])
    assert offline_share(results) == pytest.approx(0.07 / 0.09)
    assert report(results).endswith("the offline stage's share of the final rate's variance: 78%")
    assert offline_share(runs(0, [0.3, 0.5]) + runs(1, [0.3, 0.5])) == 0.0  # the stages alike: policy seeds only
    assert offline_share(runs(0, [0.3]) + runs(1, [0.7])) is None  # one seed per stage: no within variance
    assert offline_share(runs(0, [0.3, 0.5])) is None  # one stage


def test_the_handover_mix_replaces_the_paper_profiles_transition_budget_and_nothing_else() -> None:
    profile = learning_profile("paper", handover_fraction=0.25)
    paper = PROFILES["paper"]
    assert profile == dataclasses.replace(paper, collection=CollectionConfig(handover_fraction=0.25))
    assert collections.Counter(profile.collection.controller_names()) == {
        "pbvs": 200,
        "pbvs_then_random": 100,
        "random": 100,
    }
    within = learning_profile("paper", handover_fraction=0.0, handover_within_budget=True)  # the runs before
    assert within.collection == dataclasses.replace(paper.collection, handover_fraction=0.0)
    assert within.collection.transitions_per_controller == 20_000
    with pytest.raises(ValueError, match="needs a handover fraction and a profile with a budget"):
        learning_profile("quick", handover_fraction=0.25, handover_within_budget=True)
    assert learning_profile("paper") == PROFILES["paper"]
    assert learning_profile("paper", algo="sac").policy["algo"] == "sac"


def test_the_horizon_ablation_changes_the_policys_psi_and_its_steps_only() -> None:
    profile = learning_profile("paper", psi_gammas=(0.0, 0.5), policy_steps=50_000)
    paper = PROFILES["paper"]
    assert profile == dataclasses.replace(paper, policy={**paper.policy, "psi_gammas": (0.0, 0.5), "steps": 50_000})


def test_the_stages_table_reads_a_benchmarks_committed_summaries(tmp_path: Path) -> None:
    from cfpred.experiments.learning import stage_summaries

    for stage, seed, final in [(1, 0, 0.6), (0, 1, 0.9), (0, 0, 0.8), (1, 1, 0.5)]:
        run = tmp_path / f"offline_{stage}" / f"seed_{seed}"
        run.mkdir(parents=True)
        (run / "summary.json").write_text(json.dumps(_summary(None, final)))
    results = stage_summaries(tmp_path)
    assert [(r["offline_seed"], r["seed"], r["final_success_rate_100"]) for r in results] == [
        (0, 0, 0.8),
        (0, 1, 0.9),
        (1, 0, 0.6),
        (1, 1, 0.5),
    ]
    assert "the offline stage's share of the final rate's variance: 89%" in report(results, within=25_000)
    with pytest.raises(FileNotFoundError, match="holds no offline_O/seed_S/summary.json"):
        stage_summaries(tmp_path / "offline_0")


def test_two_arms_on_the_same_stages_are_compared_run_by_run(tmp_path: Path) -> None:
    from cfpred.experiments.learning import paired_report

    for arm, finals in {"ir": [0.5, 0.6, 0.7, 0.4], "clip": [0.6, 0.8, 0.7, 0.5]}.items():
        for (stage, seed), final in zip([(5, 0), (5, 1), (6, 0), (6, 1)], finals, strict=True):
            run = tmp_path / arm / f"offline_{stage}" / f"seed_{seed}"
            run.mkdir(parents=True)
            (run / "summary.json").write_text(json.dumps(_summary(20_000 if final > 0.55 else None, final)))
    text = paired_report(tmp_path / "ir", tmp_path / "clip", within=25_000)
    rows = {
        line.split("|")[1].strip(): [cell.strip() for cell in line.split("|")[2:-1]] for line in text.splitlines()[2:4]
    }
    assert rows["ir"] == ["4", "4", "2", "0", "10", "-", "-", "0.55"]  # 80 % by 25k on 2 of 4: median never
    assert rows["clip"] == ["4", "4", "3", "0", "10", "20,000", "-", "0.65"]
    assert "final rate, clip - ir, paired over 4 runs on offline stages 5, 6: 0.100 [" in text
    assert text.endswith("clip higher in 3 of 4")
    (tmp_path / "other" / "offline_7" / "seed_0").mkdir(parents=True)
    (tmp_path / "other" / "offline_7" / "seed_0" / "summary.json").write_text(json.dumps(_summary(None, 0.5)))
    with pytest.raises(FileNotFoundError, match="share no offline_O/seed_S run"):
        paired_report(tmp_path / "ir", tmp_path / "other")
