"""How right is a GVF model? Its psi against Monte-Carlo returns of the demon in the simulator.

From each held-out dataset state the saved simulator state is restored and the demon tau rolled out
``rollouts`` times for ``horizon`` steps (or until success ends the episode); the discounted sums of the
cumulant are averaged. Per gamma we report R^2 and the RMSE normalised by the returns' standard deviation,
each averaged over the cumulant's components, plus the Monte-Carlo noise floor: the mean standard error of
the returns over their standard deviation (a perfect model cannot score an NRMSE below it).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.data.dataset import OfflineDataset
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf.config import EVAL_HORIZON, EVAL_ROLLOUTS, EVAL_STATES
from cfpred.gvf.learner import dataset_fingerprint
from cfpred.gvf.model import GVFModel, GVFModelError, load, read_config
from cfpred.gvf.questions import GVFQuestions


@dataclasses.dataclass(frozen=True)
class MonteCarloTargets:
    """Demon returns at a set of dataset states.

    Attributes:
        obs_rows: Dataset observation rows of the states.
        returns: Mean returns (states, gammas, cumulant_dim).
        standard_errors: Their standard errors, same shape.
    """

    obs_rows: np.ndarray
    returns: np.ndarray
    standard_errors: np.ndarray


def choose_states(dataset: OfflineDataset, holdout: np.ndarray, count: int, seed: int) -> np.ndarray:
    """Observation rows of ``count`` states from the held-out episodes (never an episode's final state)."""
    starts = dataset.obs_index[np.isin(dataset.episode_index, holdout)]
    if len(starts) == 0:
        raise ValueError(
            "the model has no held-out episodes to evaluate on: it was trained with holdout_fraction 0, or its "
            f"dataset of {dataset.num_episodes} episodes is too small for one held-out episode"
        )
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(starts, size=min(count, len(starts)), replace=False))


def monte_carlo_targets(
    dataset: OfflineDataset,
    questions: GVFQuestions,
    obs_rows: np.ndarray,
    rollouts: int,
    horizon: int,
    seed: int,
    progress: bool = True,
) -> MonteCarloTargets:
    """Rolls the demon out from each dataset state (observation rows); see the module docstring."""
    returns, errors = monte_carlo_returns(
        dataset.env_kwargs,
        dataset.sim_states("the Monte-Carlo evaluation of a GVF")[obs_rows],
        questions,
        rollouts,
        horizon,
        seed,
        progress,
    )
    return MonteCarloTargets(obs_rows, returns, errors)


def monte_carlo_returns(
    env_kwargs: dict[str, Any],
    sim_states: np.ndarray,
    questions: GVFQuestions,
    rollouts: int,
    horizon: int,
    seed: int,
    progress: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean demon returns and their standard errors, (states, gammas, cumulant_dim) each, from each simulator
    state (``PegInHoleEnv.get_state``) of an env made with ``env_kwargs``."""
    from tqdm import tqdm

    env = PegInHoleEnv(**{**env_kwargs, "observe_image": False})
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    gammas = np.array(questions.gammas)
    discounts = gammas[None, :] ** np.arange(horizon)[:, None]  # (horizon, gammas); 0 ** 0 == 1
    returns = np.zeros((len(sim_states), len(gammas), questions.cumulant_dim))
    errors = np.zeros_like(returns)
    try:
        for i, state in enumerate(tqdm(sim_states, desc="monte-carlo", unit="state", disable=not progress)):
            samples = np.zeros((rollouts, len(gammas), questions.cumulant_dim))
            for k in range(rollouts):
                observation, _ = env.set_state(state)
                previous = observation["prev_action"].astype(np.float64)
                cumulants = np.zeros((horizon, questions.cumulant_dim))
                for t in range(horizon):
                    observation, _, terminated, _, info = env.step(questions.demon.sample(previous, rng))
                    cumulants[t] = info[questions.cumulant_key]
                    previous = observation["prev_action"].astype(np.float64)
                    if terminated:
                        break
                samples[k] = discounts.T @ cumulants
            returns[i] = samples.mean(0)
            errors[i] = samples.std(0, ddof=1) / np.sqrt(rollouts) if rollouts > 1 else 0.0
    finally:
        env.close()
    return returns, errors


def score_observations(
    model: GVFModel, observations: dict[str, np.ndarray], returns: np.ndarray, standard_errors: np.ndarray
) -> list[dict[str, Any]]:
    """Per-gamma R^2, NRMSE and Monte-Carlo noise floor of a model against the returns from the states of
    ``observations`` (``joints``, ``prev_action`` and, for an image model, ``image``; batched), averaged over
    the cumulant's components, and R^2 per component (``r2_per_component``, in the cumulant's order)."""
    inputs = {key: observations[key] for key in ("joints", "prev_action")}
    if model.image_size:
        inputs["image"] = observations["image"]
    psi = model.predict(inputs).reshape(returns.shape)
    results = []
    for g, gamma in enumerate(model.questions.gammas):
        truth, prediction = returns[:, g], psi[:, g]
        spread = truth.std(0).clip(min=1e-12)
        r2 = 1 - ((prediction - truth) ** 2).sum(0) / ((truth - truth.mean(0)) ** 2).sum(0).clip(min=1e-24)
        nrmse = np.sqrt(((prediction - truth) ** 2).mean(0)) / spread
        noise = standard_errors[:, g].mean(0) / spread
        results.append(
            {
                "gamma": gamma,
                "r2": float(r2.mean()),
                "nrmse": float(nrmse.mean()),
                "mc_noise": float(noise.mean()),
                "r2_per_component": [float(value) for value in r2],
            }
        )
    return results


def comparable_models(model_dirs: list[Path], same_holdout: bool) -> tuple[list[dict[str, Any]], list[GVFModel]]:
    """The models' configs and the models, refused unless they answer the same questions (and, with
    ``same_holdout``, hold out the same episodes) and so can be scored on the same targets.

    Raises:
        GVFModelError: the models cannot be compared.
    """
    configs = [read_config(directory) for directory in model_dirs]
    first = configs[0]
    for directory, config in zip(model_dirs[1:], configs[1:]):
        same_episodes = config["holdout_episodes"] == first["holdout_episodes"] or not same_holdout
        if config["questions"] != first["questions"] or not same_episodes:
            raise GVFModelError(
                f"{directory} answers other questions or holds out other episodes than "
                f"{model_dirs[0]}: they cannot be compared on the same targets"
            )
    return configs, [load(directory) for directory in model_dirs]


def scores_report(
    model_dirs: list[Path],
    configs: list[dict[str, Any]],
    models: list[GVFModel],
    observations: dict[str, np.ndarray],
    returns: np.ndarray,
    standard_errors: np.ndarray,
    rollouts: int,
    horizon: int,
) -> dict[str, Any]:
    """The report of :func:`evaluate_models` (and of
    :func:`cfpred.experiments.policy_states.evaluate_on_policy_states`): one entry per model."""
    return {
        "states": len(returns),
        "rollouts": rollouts,
        "horizon": horizon,
        "models": [
            {
                "model": str(directory),
                "correction": config["training"]["correction"],
                "per_gamma": score_observations(model, observations, returns, standard_errors),
            }
            for directory, config, model in zip(model_dirs, configs, models)
        ],
    }


def evaluate_models(
    model_dirs: list[Path],
    dataset: OfflineDataset,
    states: int = EVAL_STATES,
    rollouts: int = EVAL_ROLLOUTS,
    horizon: int = EVAL_HORIZON,
    seed: int = 0,
    progress: bool = True,
    unseen: bool = False,
) -> dict[str, Any]:
    """Scores each model on the same held-out states and Monte-Carlo targets.

    Args:
        unseen: ``dataset`` is one that none of the models trained on (a test collection with a seed of its
            own, whose episodes' reset seeds no training collection used): the states come from all of its
            episodes, and models trained on different datasets (holding out different episodes) compare on
            them. Otherwise the states are the first model's held-out episodes of its own dataset.

    Raises:
        GVFModelError: the models answer different questions or (not ``unseen``) hold out different
            episodes; the dataset is not the first model's own, or (``unseen``) is a model's own.
    """
    configs, models = comparable_models(model_dirs, same_holdout=not unseen)
    fingerprint = dataset_fingerprint(dataset)
    trained_on = [config.get("dataset", {}).get("fingerprint") for config in configs]
    if unseen:
        if fingerprint in trained_on:
            raise GVFModelError(
                f"{model_dirs[trained_on.index(fingerprint)]} was trained on this dataset: score on its held-out "
                "states with --dataset, or give a test collection none of the models trained on"
            )
        holdout = np.arange(dataset.num_episodes)
    elif trained_on[0] != fingerprint:
        raise GVFModelError(
            f"{model_dirs[0]} was trained on another dataset (fingerprint {trained_on[0]}): its held-out episodes "
            "are only held out of its own; give --dataset the dataset it was trained on, --test-dataset a "
            "collection none of the models trained on, or --on-policy a run"
        )
    else:
        holdout = np.array(configs[0]["holdout_episodes"])
    rows = choose_states(dataset, holdout, states, seed)
    targets = monte_carlo_targets(dataset, models[0].questions, rows, rollouts, horizon, seed, progress)
    observations: dict[str, np.ndarray] = {
        key: dataset.observations[key][rows]
        for key in ("joints", "prev_action", "image")
        if key in dataset.observations
    }
    return scores_report(
        model_dirs, configs, models, observations, targets.returns, targets.standard_errors, rollouts, horizon
    )
