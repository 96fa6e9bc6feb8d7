"""The reward-scale sweep on real (tiny) data and a real (tiny) GVF."""

from __future__ import annotations

import numpy as np

from cfpred.experiments.reward_scale import report, sweep


def test_alpha_falls_with_lambda_far_from_the_target(tiny_gvf_dir, tiny_dataset_dir) -> None:
    results = sweep(tiny_gvf_dir, tiny_dataset_dir, states=200, lambdas=(0.1, 1.0, 10.0))
    assert [r["lambda"] for r in results] == [0.1, 1.0, 10.0]
    far = [r["alpha_far"] for r in results]
    assert all(np.isnan(far)) or (far[0] > far[1] > far[2])
    assert -1.0 <= results[0]["spearman_psi_norm_vs_distance"] <= 1.0
    assert "lambda" in report(results)
