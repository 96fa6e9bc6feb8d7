"""Where a GVF's error lies: training against held-out states, each controller's states, and the states
whose previous action lies outside the random controller's action box.

The demon keeps the previous action (with small noise). From a state whose previous action is larger than
any the random controller takes (``random_max_action`` per joint), its rollouts continue a motion that only
PBVS's episodes show, and PBVS slows down as it nears the hole: no transition shows that motion kept up, so
the long horizons there rest on the network's extrapolation (a coverage gap). Scoring the same model on
its own training states separates that from generalisation: a TD solution that is wrong where it was
trained is wrong by its targets (bootstrapping, coverage), not by over-fitting.

Per state set it reports R^2 per gamma (as ``cfpred eval-gvf``), and for the held-out set the share of the
squared error that the states outside the random box carry beside their share of the states.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.data import load_dataset
from cfpred.gvf.config import EVAL_HORIZON, EVAL_ROLLOUTS, EVAL_STATES
from cfpred.gvf.evaluation import choose_states, monte_carlo_targets, score_observations
from cfpred.gvf.model import load, read_config
from cfpred.tables import format_table


def _training_rows(dataset: Any, holdout: np.ndarray, controller: str | None, count: int, seed: int) -> np.ndarray:
    """``count`` observation rows of training episodes (of ``controller``'s episodes only, when given)."""
    episodes = np.setdiff1d(np.arange(dataset.num_episodes), holdout)
    if controller is not None:
        episodes = episodes[dataset.episode_controllers[episodes] == controller]
    return choose_states(dataset, episodes, count, seed)  # choose_states draws from the episodes it is given


def diagnose(
    model_dir: Path,
    dataset_dir: Path,
    states: int = EVAL_STATES,
    rollouts: int = EVAL_ROLLOUTS,
    horizon: int = EVAL_HORIZON,
    seed: int = 0,
) -> dict[str, Any]:
    """The figures of the module docstring for the GVF in ``model_dir`` on its dataset ``dataset_dir``."""
    dataset = load_dataset(dataset_dir)
    config = read_config(model_dir)
    model = load(model_dir)
    holdout = np.array(config["holdout_episodes"])
    box = json.loads(dataset.metadata["cfpred_collection_config"])["random_max_action"]
    sets = {
        "held-out": choose_states(dataset, holdout, states, seed),
        "training, PBVS": _training_rows(dataset, holdout, "pbvs", states, seed),
        "training, random": _training_rows(dataset, holdout, "random", states, seed),
    }
    report: dict[str, Any] = {"model": str(model_dir), "random_max_action": box, "sets": {}}
    for name, rows in sets.items():
        targets = monte_carlo_targets(dataset, model.questions, rows, rollouts, horizon, seed, progress=False)
        observations = {key: dataset.observations[key][rows] for key in ("joints", "prev_action", "image")}
        scores = score_observations(model, observations, targets.returns, targets.standard_errors)
        outside = np.abs(observations["prev_action"]).max(axis=1) > box + 1e-9
        psi = model.predict(observations).reshape(targets.returns.shape)
        spread = targets.returns.std(axis=0).clip(min=1e-12)  # (gammas, components)
        squared = (((psi - targets.returns) / spread) ** 2).mean(axis=2)  # (states, gammas)
        report["sets"][name] = {
            "states": len(rows),
            "outside_random_box": float(outside.mean()),
            "per_gamma": scores,
            "error_share_outside": [
                float(squared[outside, g].sum() / squared[:, g].sum().clip(min=1e-24)) for g in range(squared.shape[1])
            ],
        }
    return report


def diagnosis_table(report: dict[str, Any]) -> str:
    """R^2 per gamma per state set, the states outside the random box, and their share of the error."""
    first = next(iter(report["sets"].values()))
    gammas = [entry["gamma"] for entry in first["per_gamma"]]
    headers = [
        "states",
        "outside the random box",
        *(f"R^2 gamma {g:g}" for g in gammas),
        *(f"error share outside, gamma {g:g}" for g in gammas),
    ]
    rows = [
        [
            name,
            f"{100 * entry['outside_random_box']:.0f} %",
            *(round(score["r2"], 3) for score in entry["per_gamma"]),
            *(f"{100 * share:.0f} %" for share in entry["error_share_outside"]),
        ]
        for name, entry in report["sets"].items()
    ]
    return format_table(headers, rows)
