"""The one episode loop: what it plays, what it shows, where it stops."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np

from cfpred.controllers import make_controller
from cfpred.envs import MAX_EPISODE_STEPS
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.episodes import Episode, Step, run_episode


def _policy(seed: int):
    controller = make_controller("random", seed=seed)
    return lambda observation, info: controller.act(observation, info)[0]


def test_every_step_is_shown_in_order_and_the_episode_adds_them_up() -> None:
    env = gym.wrappers.TimeLimit(PegInHoleEnv(observe_image=False), MAX_EPISODE_STEPS)
    resets, steps = [], []
    episode = run_episode(env, _policy(0), seed=3, on_reset=lambda o, i: resets.append(o), on_step=steps.append)
    assert len(resets) == 1 and episode.ended and episode.steps == len(steps) == MAX_EPISODE_STEPS
    assert [step.index for step in steps] == list(range(len(steps)))
    assert np.array_equal(steps[0].observation["joints"], resets[0]["joints"])
    for before, after in itertools.pairwise(steps):  # each step starts where the last one ended
        assert np.array_equal(before.next_observation["joints"], after.observation["joints"])
    assert episode.episode_return == sum(step.reward for step in steps)
    assert steps[-1].truncated and not episode.success and episode.info is steps[-1].info


def test_a_step_budget_stops_the_episode_unfinished_and_seeds_repeat_it() -> None:
    env = gym.wrappers.TimeLimit(PegInHoleEnv(observe_image=False), MAX_EPISODE_STEPS)
    recorded: list[list[Step]] = [[], []]
    for run in recorded:
        episode = run_episode(env, _policy(1), seed=5, on_step=run.append, max_steps=7)
        assert episode.steps == 7 and not episode.ended and not episode.success
    assert all(np.array_equal(a.action, b.action) for a, b in zip(*recorded))
    assert run_episode(env, _policy(1), seed=5, max_steps=0).steps == 0


def test_success_is_the_last_steps_and_ends_the_episode() -> None:
    env = gym.wrappers.TimeLimit(PegInHoleEnv(observe_image=False), MAX_EPISODE_STEPS)
    controller = make_controller("pbvs")
    episodes = []
    for seed in range(4):  # PBVS with the data's noise succeeds about 4 times in 5
        controller.reset(seed=seed)
        episodes.append(run_episode(env, lambda o, i: controller.act(o, i)[0], seed=seed))
    assert any(episode.success for episode in episodes)
    for episode in episodes:
        assert episode.ended and episode.success == (episode.steps < MAX_EPISODE_STEPS)


def test_the_ending_is_the_robot_envs_word_or_the_time_limit_and_unknown_on_the_simulator() -> None:
    env = gym.wrappers.TimeLimit(PegInHoleEnv(observe_image=False), MAX_EPISODE_STEPS)
    assert run_episode(env, _policy(2), seed=4, max_steps=3).ending is None
    robot_episode = Episode(steps=300, episode_return=0.0, ended=True, info={"ended_by": None})
    assert robot_episode.ending == "time limit"
    stopped = Episode(steps=12, episode_return=0.0, ended=True, info={"ended_by": "torque stop, joint 2"})
    assert stopped.ending == "torque stop, joint 2"
