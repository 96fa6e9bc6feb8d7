"""psi across offline stages: GVFs of several dataset seeds, each scored on its own held-out states.

Reads ``DIR/seed_S/heldout.json`` (``cfpred eval-gvf --json``'s last line: a model and its ``--compare``
models on one dataset's held-out states; or another set of states' file, ``DIR/seed_S/NAME.json``, such as
an online policy's states scored with ``eval-gvf --on-policy``) and ``DIR/seed_S/gvf_<arm>_config.json``
(each model's config: its training settings and the resampling's effective sample size), where a model's
arm is the name of its directory without ``gvf_`` (``D/gvf_ir`` is arm ``ir``). It prints R^2 per gamma
per seed and arm with the settings by which the arm differs from Algorithm 1's defaults, the mean over
seeds, and the ceiling the Monte-Carlo targets' own noise leaves (1 - NRMSE_MC^2: a perfect GVF scored
against 16 noisy rollouts gets no more).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.gvf.config import GVFTrainConfig
from cfpred.tables import format_table

POSE_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
"""The relative pose's components, in the cumulant's order (position, then rotation vector)."""
UNCOMPARED_SETTINGS = ("seed", "device", "checkpoint_interval", "log_interval")
"""Training settings that do not make an arm: the seed follows the dataset's, the rest change no result."""


def arm_settings(training: dict[str, Any]) -> str:
    """The training settings of a model's config that differ from :class:`GVFTrainConfig`'s defaults, as
    ``name=value`` joined by commas; ``Algorithm 1`` when none does (a config from before a setting existed
    has the default)."""
    defaults = dataclasses.asdict(GVFTrainConfig())
    changed = [
        f"{name}={value}"
        for name, value in training.items()
        if name in defaults and name not in UNCOMPARED_SETTINGS and value != defaults[name]
    ]
    return ", ".join(changed) or "Algorithm 1"


def load_seeds(directory: Path, states: str = "heldout") -> list[dict[str, Any]]:
    """One row per seed and model: seed, arm, its settings, R^2 and MC noise per gamma (and R^2 per cumulant
    component), effective sample size; from each ``seed_S/<states>.json``.

    Raises:
        FileNotFoundError: ``directory`` holds no ``seed_*/<states>.json``.
    """
    rows = []
    files = sorted(Path(directory).glob(f"seed_*/{states}.json"), key=lambda path: int(path.parent.name[5:]))
    if not files:
        raise FileNotFoundError(f"{directory} holds no seed_*/{states}.json (cfpred eval-gvf --json)")
    for file in files:
        report = json.loads(file.read_text())
        for model in report["models"]:
            arm = Path(model["model"]).name.removeprefix("gvf_")
            config_file = file.parent / f"gvf_{arm}_config.json"
            config = json.loads(config_file.read_text()) if config_file.exists() else {}
            resampling = config.get("resampling")
            training = config.get("training")
            rows.append(
                {
                    "seed": int(file.parent.name[5:]),
                    "arm": arm,
                    "settings": f"correction={model['correction']}" if training is None else arm_settings(training),
                    "gammas": [g["gamma"] for g in model["per_gamma"]],
                    "r2": [g["r2"] for g in model["per_gamma"]],
                    "r2_components": [g.get("r2_per_component") for g in model["per_gamma"]],
                    "mc_noise": [g["mc_noise"] for g in model["per_gamma"]],
                    "ess": None if resampling is None else resampling["effective_sample_size"],
                }
            )
    return rows


def _by_arm(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The rows of each arm, the arms in the order they first appear."""
    arms: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        arms.setdefault(row["arm"], []).append(row)
    return arms


def seeds_table(rows: list[dict[str, Any]]) -> str:
    """Per seed and arm, then the mean over seeds per arm (in the order the arms first appear), then the
    MC-noise ceiling."""
    gammas = rows[0]["gammas"]
    headers = ["seed", "arm", "settings", *(f"R^2 gamma {g:g}" for g in gammas), "resampling ESS"]

    def ess(value: float | None) -> str:
        return "-" if value is None else f"{100 * value:.1f} %"

    table = [[r["seed"], r["arm"], r["settings"], *(round(v, 3) for v in r["r2"]), ess(r["ess"])] for r in rows]
    for arm, chosen in _by_arm(rows).items():
        mean = np.mean([r["r2"] for r in chosen], axis=0)
        table.append([f"mean of {len(chosen)}", arm, chosen[0]["settings"], *(round(float(v), 3) for v in mean), ""])
    ceiling = 1 - np.mean([np.square(r["mc_noise"]) for r in rows], axis=0)
    table.append(["MC ceiling", "", "", *(round(float(v), 3) for v in ceiling), ""])
    return format_table(headers, table)


def components_table(rows: list[dict[str, Any]], gamma: float, names: tuple[str, ...] = POSE_COMPONENTS) -> str:
    """The mean over seeds, per arm, of R^2 per cumulant component at discount ``gamma``: which parts of the
    prediction fail.

    Raises:
        ValueError: ``gamma`` is not one of the models' discounts, or a report has no per-component R^2.
    """
    if gamma not in rows[0]["gammas"]:
        raise ValueError(f"gamma {gamma:g} is not one of the models' discounts {rows[0]['gammas']}")
    index = rows[0]["gammas"].index(gamma)
    if any(r["r2_components"][index] is None for r in rows):
        raise ValueError("a report has no per-component R^2 (eval-gvf from before it was written)")
    table = []
    for arm, chosen in _by_arm(rows).items():
        mean = np.mean([r["r2_components"][index] for r in chosen], axis=0)
        table.append([f"mean of {len(chosen)}", arm, *(round(float(v), 3) for v in mean)])
    return format_table(["seeds", "arm", *(f"R^2 {name}, gamma {gamma:g}" for name in names)], table)


def outcomes_table(rows: list[dict[str, Any]], online_roots: list[Path]) -> str:
    """Each GVF's own figures (resampling ESS, held-out R^2 per gamma) beside the online runs trained on it,
    and Spearman's rank correlation of each figure with their mean final rate over the GVFs: whether what a
    GVF shows before the online stage tells how its policies will fare (issue 27's check before the online
    stage).

    Args:
        rows: :func:`load_seeds`'s rows (a GVF per seed and arm).
        online_roots: Learning-benchmark roots laid out as ``ROOT/offline_S/seed_P/summary.json``, each
            named by the arm whose GVFs its runs read (``results/x/clip`` holds the runs on arm ``clip``).

    Raises:
        FileNotFoundError: a root holds no summaries, or no GVF of ``rows`` has runs.
        ValueError: fewer than 3 GVFs have runs (no rank correlation to speak of).
    """
    from scipy.stats import spearmanr

    from cfpred.experiments.learning import stage_summaries

    runs: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for root in online_roots:
        for summary in stage_summaries(root):
            runs.setdefault((summary["offline_seed"], Path(root).name), []).append(summary)
    matched = [(r, runs[(r["seed"], r["arm"])]) for r in rows if (r["seed"], r["arm"]) in runs]
    if len(matched) < 3:
        raise ValueError(f"{len(matched)} of the GVFs have online runs under {[str(r) for r in online_roots]}: need 3")
    gammas = matched[0][0]["gammas"]
    finals = [float(np.mean([s["final_success_rate_100"] for s in summaries])) for _, summaries in matched]
    table = [
        [
            row["seed"],
            row["arm"],
            "-" if row["ess"] is None else f"{100 * row['ess']:.1f} %",
            *(round(v, 3) for v in row["r2"]),
            len(summaries),
            round(final, 3),
        ]
        for (row, summaries), final in zip(matched, finals, strict=True)
    ]
    headers = ["seed", "arm", "resampling ESS", *(f"R^2 gamma {g:g}" for g in gammas), "runs", "mean final rate"]
    figures = {"resampling ESS": [r["ess"] for r, _ in matched]}
    figures.update({f"R^2 gamma {g:g}": [r["r2"][i] for r, _ in matched] for i, g in enumerate(gammas)})
    correlations = []
    for name, values in figures.items():
        if any(v is None for v in values):
            continue
        rho, p_value = spearmanr(values, finals)
        correlations.append(f"{name}: rho {rho:+.2f} (p {p_value:.2f})")
    return (
        format_table(headers, table)
        + f"\nSpearman's rank correlation with the mean final rate over {len(matched)} GVFs: "
        + "; ".join(correlations)
    )
