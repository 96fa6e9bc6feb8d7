"""The table of psi across offline stages, from eval-gvf's JSON files as the psi diagnosis commits them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cfpred.experiments.gvf_seeds import load_seeds, seeds_table


def _report(correction: str, r2: list[float]) -> dict:
    per_gamma = [{"gamma": g, "r2": v, "mc_noise": 0.1 * i} for i, (g, v) in enumerate(zip((0.0, 0.9), r2))]
    return {"correction": correction, "per_gamma": per_gamma}


def test_seeds_are_tabled_with_their_mean_and_the_noise_ceiling(tmp_path: Path) -> None:
    for seed, (ir, none) in {10: ([0.8, 0.1], [0.9, 0.0]), 2: ([0.6, 0.3], [0.7, 0.2])}.items():
        folder = tmp_path / f"seed_{seed}"
        folder.mkdir()
        report = {"models": [_report("ir", ir), _report("none", none)]}
        (folder / "heldout.json").write_text(json.dumps(report))
        (folder / "gvf_ir_config.json").write_text(json.dumps({"resampling": {"effective_sample_size": 0.012}}))
    rows = load_seeds(tmp_path)
    assert [(r["seed"], r["correction"]) for r in rows] == [(2, "ir"), (2, "none"), (10, "ir"), (10, "none")]
    table = seeds_table(rows)
    assert "| mean of 2  |         ir |         0.7 |           0.2 |" in table
    assert "1.2 %" in table and "| MC ceiling |            |           1 |          0.99 |" in table


def test_a_directory_without_reports_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="seed_\\*/heldout.json"):
        load_seeds(tmp_path)
