"""Prior data: the dataset's transitions as the online env would have given them."""

from __future__ import annotations

import numpy as np

from cfpred.data import load_dataset
from cfpred.gvf import load
from cfpred.rl.prior import prior_transitions
from cfpred.rl.wrappers import make_counterfactual_env


def test_prior_transitions_match_a_replay_through_the_online_env(tiny_gvf_dir, tiny_dataset_dir) -> None:
    """A random-controller episode (every action expressible at 0.3) replayed through the online env gives
    the same states, actions and rewards as the prior transitions made from the dataset."""
    env = make_counterfactual_env(load(tiny_gvf_dir), action_scale=0.3)
    dataset = load_dataset(tiny_dataset_dir)
    transitions = prior_transitions(tiny_dataset_dir, env, 0.3)
    expressible = np.abs(dataset.actions / 0.3).max(axis=1) <= 1
    assert len(transitions) == expressible.sum() > 0
    assert all(np.abs(action).max() <= 1 for _, _, action, *_ in transitions)

    episode = int(np.flatnonzero(dataset.episode_controllers == "random")[0])
    steps = np.flatnonzero(dataset.episode_index == episode)
    assert expressible[steps].all()
    ours = [t for t, i in zip(transitions, np.flatnonzero(expressible), strict=True) if i in set(steps)]
    state, _ = env.reset(seed=int(dataset.episode_seeds[episode]))
    for (prior_state, prior_next, _, reward, terminated, _), i in zip(ours, steps, strict=True):
        np.testing.assert_allclose(state, prior_state, rtol=1e-4, atol=1e-5)
        state, online_reward, online_terminated, _, _ = env.step(dataset.actions[i] / 0.3)
        np.testing.assert_allclose(state, prior_next, rtol=1e-4, atol=1e-5)
        assert abs(online_reward - reward) < 1e-4 and online_terminated == terminated
    env.close()
