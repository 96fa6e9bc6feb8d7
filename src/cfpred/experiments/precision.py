"""How precise is psi where precision matters? The GVF's position error by distance to the target.

For dataset transitions s_t -> s_{t+1}, the gamma = 0 outputs of psi(s_t) predict the position part of the
next relative pose under the demon. This compares them with the logged next pose and reports the error
by the true distance to the target. It is an upper bound on the GVF's own error: the logged action is
the behaviour's, which differs from the demon's a_{t-1} + N(0, 0.05^2) by about a millimetre per step.
The hole's clearance is 0.75 mm per side and its chamfer 5 mm wide: the error near the target says what
a policy can do from psi alone and what it must leave to force and compliance.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.data import load_dataset
from cfpred.gvf import load
from cfpred.tables import format_table

DISTANCE_BINS = (0.0, 0.01, 0.02, 0.05, 0.10, 0.20, np.inf)
"""Edges of the distance bins (m)."""


def position_error_by_distance(
    gvf_dir: Path, dataset_dir: Path, transitions: int = 3000, seed: int = 0, bins: tuple[float, ...] = DISTANCE_BINS
) -> list[dict[str, Any]]:
    """One row per distance bin: transitions in it, median and 90th-percentile position error (m)."""
    dataset = load_dataset(dataset_dir)
    model = load(gvf_dir)
    if 0.0 not in model.questions.gammas:
        raise ValueError(f"the GVF has no gamma = 0 outputs (gammas {model.questions.gammas})")
    first = model.questions.gammas.index(0.0) * model.questions.cumulant_dim
    chosen = np.sort(
        np.random.default_rng(seed).choice(
            dataset.num_transitions, size=min(transitions, dataset.num_transitions), replace=False
        )
    )
    rows = dataset.obs_index[chosen]
    observation = {
        key: dataset.observations[key][rows]
        for key in ("image", "joints", "prev_action")
        if key in dataset.observations
    }
    psi = model.predict(observation)
    poses = dataset.infos["relative_pose"]
    error = np.linalg.norm(psi[:, first : first + 3] - poses[rows + 1, :3], axis=1)
    distance = np.linalg.norm(poses[rows, :3], axis=1)
    results = []
    for low, high in itertools.pairwise(bins):
        inside = (distance >= low) & (distance < high)
        results.append(
            {
                "low": low,
                "high": high,
                "transitions": int(inside.sum()),
                "median_error": float(np.median(error[inside])) if inside.any() else float("nan"),
                "p90_error": float(np.percentile(error[inside], 90)) if inside.any() else float("nan"),
            }
        )
    return results


def report(results: list[dict[str, Any]]) -> str:
    """The table, distances in cm and errors in mm."""

    def label(row: dict[str, Any]) -> str:
        high = "" if np.isinf(row["high"]) else f"{100 * row['high']:g}"
        return f"{100 * row['low']:g}-{high} cm" if high else f">= {100 * row['low']:g} cm"

    rows = [[label(r), r["transitions"], 1000 * r["median_error"], 1000 * r["p90_error"]] for r in results]
    return format_table(["distance to target", "transitions", "median error (mm)", "90th percentile (mm)"], rows)
