"""A GVF scored on the states a trained policy visits: the states psi is read on online, which the offline
data may cover poorly (``cfpred eval-gvf --policy-run``).

It reads a finished ``train-policy`` run, so it sits above both the GVF and the online learner.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cfpred.episodes import deterministic, run_episode
from cfpred.gvf.config import EVAL_HORIZON, EVAL_ROLLOUTS, EVAL_STATES
from cfpred.gvf.evaluation import comparable_models, monte_carlo_returns, scores_report
from cfpred.rl.train import load_finished_run
from cfpred.seeding import stream_rng, stream_seed


def policy_states(
    run_dir: Path, count: int, episodes: int, seed: int
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    """``count`` states that a finished ``train-policy`` run's policy visits: their simulator states, raw
    observations and the env's arguments, drawn uniformly from the steps of ``episodes`` deterministic
    episodes. These are the states psi is read on online, which the offline data may cover poorly. The env
    renders images even for a run whose state and reward need none (a true-pose run).
    """
    config, env, agent = load_finished_run(run_dir, observe_image=True)
    sim_states, observations = [], []

    def record(*_: Any) -> None:
        sim_states.append(env.get_wrapper_attr("get_state")())
        observations.append(env.get_wrapper_attr("last_observation"))

    for episode in range(episodes):
        run_episode(env, deterministic(agent), stream_seed(seed, "policy-states", episode), record, record)
        del sim_states[-1], observations[-1]  # the state the episode ended in: no action was chosen there
    env.close()
    rows = np.sort(stream_rng(seed, "policy-state-draw").choice(len(sim_states), min(count, len(sim_states)), False))
    stacked = {key: np.stack([observations[i][key] for i in rows]) for key in ("image", "joints", "prev_action")}
    return np.stack([sim_states[i] for i in rows]), stacked, dict(config.env_kwargs)


def evaluate_on_policy_states(
    model_dirs: list[Path],
    run_dir: Path,
    states: int = EVAL_STATES,
    rollouts: int = EVAL_ROLLOUTS,
    horizon: int = EVAL_HORIZON,
    seed: int = 0,
    episodes: int = 10,
    progress: bool = True,
) -> dict[str, Any]:
    """Scores each model on states visited by a trained policy (see :func:`policy_states`), in the same report
    format as :func:`~cfpred.gvf.evaluation.evaluate_models` plus ``state_source``.

    Raises:
        GVFModelError: the models answer different questions.
    """
    configs, models = comparable_models(model_dirs, same_holdout=False)
    sim_states, observations, env_kwargs = policy_states(run_dir, states, episodes, seed)
    returns, errors = monte_carlo_returns(
        env_kwargs, sim_states, models[0].questions, rollouts, horizon, seed, progress
    )
    report = scores_report(model_dirs, configs, models, observations, returns, errors, rollouts, horizon)
    return {**report, "state_source": f"policy of {run_dir}"}
