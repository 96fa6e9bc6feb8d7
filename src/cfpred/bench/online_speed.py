"""Online throughput: our env + GVF + SAC against bare SB3 SAC on a toy 31-D env with the same networks.

Both runs use the training's SAC settings (``PolicyTrainConfig.sac_kwargs``: networks 64 x 64, batch 256,
one gradient step per env step, fused Adam) and are timed after ``learning_starts``, so both include every
SAC update; the ratio ours / toy is what the simulator, the renderer and the GVF forward pass cost on top of
SAC itself. Issue target: >= 0.6.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cfpred.bench.table import format_table
from cfpred.gvf import GVFQuestions
from cfpred.gvf.model import GVFModel, save
from cfpred.gvf.network import NetworkConfig
from cfpred.rl.train import PolicyTrainConfig
from cfpred.rl.wrappers import make_counterfactual_env
from cfpred.threads import use_available_cores


class ToyEnv(gym.Env):
    """31-D observations drawn at random, 7-D actions, 100-step episodes: no simulation cost at all."""

    def __init__(self, size: int = 31) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = spaces.Box(-1, 1, (7,), np.float32)
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._steps = 0
        return self.np_random.normal(size=self.observation_space.shape).astype(np.float32), {}

    def step(self, action):
        self._steps += 1
        observation = self.np_random.normal(size=self.observation_space.shape).astype(np.float32)
        return observation, float(-np.sum(action**2)), False, self._steps >= 100, {}


def _steps_per_second(env: gym.Env, steps: int, learning_starts: int, seed: int) -> float:
    from stable_baselines3 import SAC

    settings = {**PolicyTrainConfig(gvf="", seed=seed).sac_kwargs(), "learning_starts": learning_starts}
    model = SAC("MlpPolicy", env, **settings)
    model.learn(total_timesteps=learning_starts + 50)  # fill the buffer past learning_starts, warm up
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def measure(steps: int = 2000, learning_starts: int = 300, seed: int = 0) -> dict[str, Any]:
    """Times both runs in this process, one after the other; returns the figures."""
    threads = use_available_cores()
    questions = GVFQuestions()
    model = GVFModel(questions, NetworkConfig(image_size=84, joint_dim=7, action_dim=7,
                                              num_outputs=questions.num_outputs))
    with tempfile.TemporaryDirectory() as scratch:
        save(model, Path(scratch))
        ours = _steps_per_second(make_counterfactual_env(model, seed=seed), steps, learning_starts, seed)
    toy = _steps_per_second(ToyEnv(), steps, learning_starts, seed)
    return {"threads": threads, "steps": steps, "ours_steps_per_s": ours, "toy_steps_per_s": toy, "ratio": ours / toy}


def report(figures: dict[str, Any]) -> str:
    """The benchmark table."""
    rows = [["cfpred: PegInHole + GVF [psi, F] + SAC", figures["ours_steps_per_s"], figures["ratio"]],
            ["bare SB3 SAC on a toy 31-D env", figures["toy_steps_per_s"], 1.0]]
    return (f"Online env steps/s including SAC updates, {figures['threads']} threads, {figures['steps']} timed steps\n"
            + format_table(["run", "steps/s", "ratio to toy"], rows))
