"""The GVF precision table on real (tiny) data and a real (tiny) GVF."""

from __future__ import annotations

import numpy as np

from cfpred.data import load_dataset
from cfpred.experiments.precision import position_error_by_distance, report


def test_every_sampled_transition_falls_in_one_bin(tiny_gvf_dir, tiny_dataset_dir) -> None:
    total = load_dataset(tiny_dataset_dir).num_transitions
    results = position_error_by_distance(tiny_gvf_dir, tiny_dataset_dir, transitions=150)
    assert sum(r["transitions"] for r in results) == min(150, total)
    filled = [r for r in results if r["transitions"]]
    assert filled and all(0 <= r["median_error"] <= r["p90_error"] < 1.0 for r in filled)
    assert all(np.isnan(r["median_error"]) for r in results if not r["transitions"])
    assert "median error (mm)" in report(results)
