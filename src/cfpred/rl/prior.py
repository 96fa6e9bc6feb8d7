"""Offline transitions as the online agent sees them, to prefill its replay buffer.

RLPD (Ball et al. 2023) and SERL put prior data into the online agent's replay buffer; here the prior data
are the very runs the GVF learned from. Each transition is mapped through the online env's own wrappers:
the state [psi, F] of both observations from one batched GVF pass, the action divided by the policy's
action scale, and the reward of ``AuxiliaryRewardWrapper`` (alpha of the next state, or the success reward).
A transition whose action the policy cannot express (a joint velocity beyond ``action_scale``, as PBVS's
fast approach moves are) is left out, so every stored action is one the policy could have taken.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import gymnasium as gym

    from cfpred.rl.learners import Transition


def prior_transitions(dataset_dir: Path, env: gym.Env, action_scale: float) -> list[Transition]:
    """The dataset's expressible transitions, in its order, as (state, next state, action, reward, terminated,
    truncated) for an agent on ``env`` (a :func:`cfpred.rl.wrappers.make_counterfactual_env`).

    Raises:
        DatasetError: the dataset is missing or invalid.
    """
    from cfpred.data import load_dataset

    dataset = load_dataset(dataset_dir)
    model = env.get_wrapper_attr("model")
    psi = model.predict(dataset.observations).astype(np.float32)
    states = env.get_wrapper_attr("policy_state")(psi, dataset.observations["torques"])
    alphas = env.get_wrapper_attr("alpha_of")(psi)
    reward_of = env.get_wrapper_attr("reward_of")
    actions = (dataset.actions / action_scale).astype(np.float32)
    expressible = np.abs(actions).max(axis=1) <= 1.0
    transitions = []
    for i in np.flatnonzero(expressible):
        row = int(dataset.obs_index[i])
        terminated, truncated = bool(dataset.terminated[i]), bool(dataset.truncated[i])
        reward = float(reward_of(alphas[row + 1], np.bool_(terminated)))
        transitions.append((states[row], states[row + 1], actions[i], reward, terminated, truncated))
    return transitions
