"""Prior data: the dataset's transitions as the online env would have given them."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.data import load_dataset
from cfpred.gvf import load
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.prior import prior_transitions
from cfpred.rl.wrappers import make_online_env


@pytest.mark.parametrize(("state", "reward"), [("psi", "auxiliary"), ("true_pose", "oracle"), ("psi", "terminal")])
def test_prior_transitions_match_a_replay_through_the_online_env(tiny_gvf_dir, tiny_dataset_dir, state, reward) -> None:
    """A random-controller episode (every action expressible at 0.3) replayed through the online env gives
    the same states, actions and rewards as the prior transitions made from the dataset, for a state and a
    reward read from psi, from the dataset's infos and from replayed simulator states."""
    config = PolicyTrainConfig(gvf=str(tiny_gvf_dir), state=state, reward=reward, action_scale=0.3)
    env = make_online_env(config, load(tiny_gvf_dir) if config.needs_gvf else None)
    dataset = load_dataset(tiny_dataset_dir)
    transitions = prior_transitions(tiny_dataset_dir, env, config)
    expressible = np.abs(dataset.actions / 0.3).max(axis=1) <= 1
    assert len(transitions) == expressible.sum() > 0
    assert all(np.abs(t.action).max() <= 1 and not t.operator for t in transitions)

    episode = int(np.flatnonzero(dataset.episode_controllers == "random")[0])
    steps = np.flatnonzero(dataset.episode_index == episode)
    assert expressible[steps].all()
    ours = [t for t, i in zip(transitions, np.flatnonzero(expressible), strict=True) if i in set(steps)]
    state_now, _ = env.reset(seed=int(dataset.episode_seeds[episode]))
    rewards = []
    for (prior_state, prior_next, _, reward_then, terminated, *_), i in zip(ours, steps, strict=True):
        np.testing.assert_allclose(state_now, prior_state, rtol=1e-4, atol=1e-5)
        state_now, online_reward, online_terminated, online_truncated, _ = env.step(dataset.actions[i] / 0.3)
        np.testing.assert_allclose(state_now, prior_next, rtol=1e-4, atol=1e-5)
        assert online_terminated == terminated
        if bool(dataset.truncated[i]) and not online_truncated:  # the tiny dataset's step limit is shorter
            assert reward_then == pytest.approx(-10.0 if reward == "terminal" else online_reward, abs=1e-6)
            continue
        assert abs(online_reward - reward_then) < 1e-4
        rewards.append(reward_then)
    assert len(set(rewards)) > 1 or reward == "terminal"  # dense rewards vary along the episode
    env.close()


def test_a_loaded_dataset_gives_the_same_transitions_and_another_one_is_refused(
    tiny_gvf_dir, tiny_dataset_dir, tmp_path
) -> None:
    """The pipeline hands over the dataset it loaded for the GVF; it must be the prior data's directory's."""
    from cfpred.data import CollectionConfig, collect

    config = PolicyTrainConfig(gvf=str(tiny_gvf_dir), action_scale=0.3)
    env = make_online_env(config, load(tiny_gvf_dir))
    read = prior_transitions(tiny_dataset_dir, env, config)
    handed = prior_transitions(tiny_dataset_dir, env, config, load_dataset(tiny_dataset_dir))
    assert len(read) == len(handed) > 0
    assert all(np.array_equal(a.observation, b.observation) and a.reward == b.reward for a, b in zip(read, handed))
    other = load_dataset(collect(tmp_path / "other", CollectionConfig(runs=1, seed=99, max_steps=5), progress=False))
    with pytest.raises(ValueError, match="is not the dataset in .*: their episodes differ"):
        prior_transitions(tiny_dataset_dir, env, config, other)
    env.close()
