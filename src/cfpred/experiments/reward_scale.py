"""How informative is the auxiliary reward alpha = exp(-lambda ||psi||) for a given lambda?

On dataset states, with psi from a trained GVF, it reports the rank correlation of ||psi|| with the true
distance to the target ``||relative_pose[:3]||`` (the same for every lambda: alpha is monotone in ||psi||),
then for each lambda the mean alpha far from the target (> 10 cm), near it (< 2 cm) and their contrast. A
useful lambda keeps alpha graded far away (not ~0 everywhere) and close to 1 only near the target. This is a
cheap proxy, not a learning sweep.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cfpred.data import load_dataset
from cfpred.gvf import load
from cfpred.tables import format_table

LAMBDAS = (0.1, 0.3, 1.0, 3.0, 10.0)


def _rank(values: np.ndarray) -> np.ndarray:
    ranks = np.empty(len(values))
    ranks[np.argsort(values)] = np.arange(len(values))
    return ranks


def sweep(
    gvf_dir: Path, dataset_dir: Path, states: int = 2000, seed: int = 0, lambdas: tuple[float, ...] = LAMBDAS
) -> list[dict[str, Any]]:
    """One row of figures per lambda."""
    dataset = load_dataset(dataset_dir)
    model = load(gvf_dir)
    rows = np.sort(
        np.random.default_rng(seed).choice(
            len(dataset.observations["joints"]), size=min(states, len(dataset.observations["joints"])), replace=False
        )
    )
    observation = {key: dataset.observations[key][rows] for key in ("image", "joints", "prev_action")}
    psi_norm = np.linalg.norm(model.predict(observation), axis=1)
    distance = np.linalg.norm(dataset.infos["relative_pose"][rows, :3], axis=1)
    far, near = distance > 0.10, distance < 0.02
    correlation = float(np.corrcoef(_rank(psi_norm), _rank(distance))[0, 1])
    results = []
    for lam in lambdas:
        alpha = np.exp(-lam * psi_norm)
        far_mean = float(alpha[far].mean()) if far.any() else float("nan")
        near_mean = float(alpha[near].mean()) if near.any() else float("nan")
        results.append(
            {
                "lambda": lam,
                "spearman_psi_norm_vs_distance": correlation,
                "alpha_far": far_mean,
                "alpha_near": near_mean,
                "contrast": near_mean - far_mean,
            }
        )
    return results


def report(results: list[dict[str, Any]]) -> str:
    """The sweep table."""
    rows = [[r["lambda"], r["alpha_far"], r["alpha_near"], r["contrast"]] for r in results]
    return (
        f"rank correlation of ||psi|| with the true distance to the target: "
        f"{results[0]['spearman_psi_norm_vs_distance']:.2f}\n"
        + format_table(["lambda", "alpha far (>10 cm)", "alpha near (<2 cm)", "contrast"], rows)
    )
