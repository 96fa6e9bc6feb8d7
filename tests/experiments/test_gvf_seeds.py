"""The table of psi across offline stages, from eval-gvf's JSON files as the psi diagnosis commits them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cfpred.experiments.gvf_seeds import components_table, load_seeds, seeds_table


def _report(model: str, correction: str, r2: list[float]) -> dict:
    per_gamma = [{"gamma": g, "r2": v, "mc_noise": 0.1 * i} for i, (g, v) in enumerate(zip((0.0, 0.9), r2))]
    return {"model": model, "correction": correction, "per_gamma": per_gamma}


def test_seeds_are_tabled_with_their_mean_and_the_noise_ceiling(tmp_path: Path) -> None:
    for seed, (ir, clipped) in {10: ([0.8, 0.1], [0.9, 0.0]), 2: ([0.6, 0.3], [0.7, 0.2])}.items():
        folder = tmp_path / f"seed_{seed}"
        folder.mkdir()
        report = {"models": [_report(f"runs/s{seed}/gvf_ir", "ir", ir), _report("gvf_clip", "ir", clipped)]}
        (folder / "heldout.json").write_text(json.dumps(report))
        config = {"training": {"correction": "ir", "seed": seed}, "resampling": {"effective_sample_size": 0.012}}
        (folder / "gvf_ir_config.json").write_text(json.dumps(config))
        config = {"training": {"correction": "ir", "rho_clip": 1.0, "seed": seed}, "resampling": None}
        (folder / "gvf_clip_config.json").write_text(json.dumps(config))
    rows = load_seeds(tmp_path)
    assert [(r["seed"], r["arm"]) for r in rows] == [(2, "ir"), (2, "clip"), (10, "ir"), (10, "clip")]
    assert [r["settings"] for r in rows[:2]] == ["Algorithm 1", "rho_clip=1.0"]
    table = seeds_table(rows)
    assert "| mean of 2  |   ir |  Algorithm 1 |         0.7 |           0.2 |" in table
    assert "| mean of 2  | clip | rho_clip=1.0 |         0.8 |           0.1 |" in table
    assert "1.2 %" in table and "| MC ceiling |      |              |           1 |          0.99 |" in table


def test_a_model_without_its_config_is_named_by_its_correction(tmp_path: Path) -> None:
    (tmp_path / "seed_0").mkdir()
    (tmp_path / "seed_0" / "heldout.json").write_text(json.dumps({"models": [_report("gvf_none", "none", [1, 0])]}))
    assert load_seeds(tmp_path)[0]["settings"] == "correction=none"


def test_a_directory_without_reports_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="seed_\\*/heldout.json"):
        load_seeds(tmp_path)


def test_another_set_of_states_and_the_components_are_tabled(tmp_path: Path) -> None:
    for seed, r2 in {0: [0.2, -0.4], 1: [0.4, -0.2]}.items():
        (tmp_path / f"seed_{seed}").mkdir()
        report = _report("gvf_ir", "ir", [0.9, 0.1])
        report["per_gamma"][1]["r2_per_component"] = [r2[0], r2[1], 1.0, 1.0, 1.0, 1.0]
        (tmp_path / f"seed_{seed}" / "late.json").write_text(json.dumps({"models": [report]}))
    rows = load_seeds(tmp_path, "late")
    table = components_table(rows, 0.9)
    assert "| mean of 2 |  ir |              0.3 |             -0.3 |" in table
    with pytest.raises(ValueError, match="gamma 0.8 is not one of"):
        components_table(rows, 0.8)
    with pytest.raises(ValueError, match="no per-component"):
        components_table(rows, 0.0)
    with pytest.raises(FileNotFoundError, match="seed_\\*/heldout.json"):
        load_seeds(tmp_path)


def test_each_gvfs_figures_are_ranked_against_its_online_runs(tmp_path: Path) -> None:
    from cfpred.experiments.gvf_seeds import outcomes_table

    finals = {(1, "ir"): [0.3, 0.5], (2, "ir"): [0.6, 0.8], (3, "ir"): [0.9, 0.9], (3, "clip"): [0.2]}
    for seed, r2 in {1: [0.5, -0.4], 2: [0.6, 0.1], 3: [0.9, 0.2]}.items():
        folder = tmp_path / "scores" / f"seed_{seed}"
        folder.mkdir(parents=True)
        report = {"models": [_report("gvf_ir", "ir", r2), _report("gvf_clip", "ir", r2)]}
        (folder / "heldout.json").write_text(json.dumps(report))
        config = {"training": {"seed": seed}, "resampling": {"effective_sample_size": 0.01 * seed}}
        (folder / "gvf_ir_config.json").write_text(json.dumps(config))
    for (stage, arm), rates in finals.items():
        for policy_seed, rate in enumerate(rates):
            run = tmp_path / "online" / arm / f"offline_{stage}" / f"seed_{policy_seed}"
            run.mkdir(parents=True)
            (run / "summary.json").write_text(json.dumps({"final_success_rate_100": rate}))
    rows = load_seeds(tmp_path / "scores")
    text = outcomes_table(rows, [tmp_path / "online" / "ir"])  # the clip runs are not asked for
    assert "| 2    |  ir |          2.0 % |         0.6 |           0.1 |    2 |             0.7 |" in text
    ranks = "resampling ESS: rho +1.00 (p 0.00); R^2 gamma 0: rho +1.00 (p 0.00); R^2 gamma 0.9: rho +1.00 (p 0.00)"
    assert text.endswith(f"over 3 GVFs: {ranks}")
    with pytest.raises(ValueError, match="2 of the GVFs have online runs"):
        outcomes_table([r for r in rows if r["seed"] != 3], [tmp_path / "online" / "ir"])
