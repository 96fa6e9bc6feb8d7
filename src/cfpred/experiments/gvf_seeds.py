"""psi across offline stages: GVFs of several dataset seeds, each scored on its own held-out states.

Reads ``DIR/seed_S/heldout.json`` (``cfpred eval-gvf --json``'s last line: a model and its ``--compare``
models on one dataset's held-out states) and ``DIR/seed_S/gvf_<correction>_config.json`` (each model's
config, for the resampling's effective sample size), and prints R^2 per gamma per seed and correction, the
mean over seeds, and the ceiling the Monte-Carlo targets' own noise leaves (1 - NRMSE_MC^2: a perfect GVF
scored against 16 noisy rollouts gets no more).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.tables import format_table


def load_seeds(directory: Path) -> list[dict[str, Any]]:
    """One row per seed and model: seed, correction, R^2 and MC noise per gamma, effective sample size.

    Raises:
        FileNotFoundError: ``directory`` holds no ``seed_*/heldout.json``.
    """
    rows = []
    files = sorted(Path(directory).glob("seed_*/heldout.json"), key=lambda path: int(path.parent.name[5:]))
    if not files:
        raise FileNotFoundError(f"{directory} holds no seed_*/heldout.json (cfpred eval-gvf --json)")
    for file in files:
        report = json.loads(file.read_text())
        for model in report["models"]:
            config_file = file.parent / f"gvf_{model['correction']}_config.json"
            resampling = json.loads(config_file.read_text()).get("resampling") if config_file.exists() else None
            rows.append(
                {
                    "seed": int(file.parent.name[5:]),
                    "correction": model["correction"],
                    "gammas": [g["gamma"] for g in model["per_gamma"]],
                    "r2": [g["r2"] for g in model["per_gamma"]],
                    "mc_noise": [g["mc_noise"] for g in model["per_gamma"]],
                    "ess": None if resampling is None else resampling["effective_sample_size"],
                }
            )
    return rows


def seeds_table(rows: list[dict[str, Any]]) -> str:
    """Per seed and correction, then the mean over seeds per correction, then the MC-noise ceiling."""
    gammas = rows[0]["gammas"]
    headers = ["seed", "correction", *(f"R^2 gamma {g:g}" for g in gammas), "resampling ESS"]

    def ess(value: float | None) -> str:
        return "-" if value is None else f"{100 * value:.1f} %"

    table = [[r["seed"], r["correction"], *(round(v, 3) for v in r["r2"]), ess(r["ess"])] for r in rows]
    for correction in sorted({r["correction"] for r in rows}):
        chosen = [r for r in rows if r["correction"] == correction]
        mean = np.mean([r["r2"] for r in chosen], axis=0)
        table.append([f"mean of {len(chosen)}", correction, *(round(float(v), 3) for v in mean), ""])
    ceiling = 1 - np.mean([np.square(r["mc_noise"]) for r in rows], axis=0)
    table.append(["MC ceiling", "", *(round(float(v), 3) for v in ceiling), ""])
    return format_table(headers, table)
