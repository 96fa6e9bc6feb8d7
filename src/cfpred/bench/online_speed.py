"""Online throughput: env + GVF alone (the limit), cfpred's training loop, and bare SB3 / SBX SAC on a toy env.

Every run uses the training's agent settings (``PolicyTrainConfig``: networks 64 x 64, batch 256) and is
timed after ``learning_starts``, so it includes every update. Rows:

- *env + GVF, random actions*: PegInHole + the GVF's [psi, F] + the auxiliary reward, no learning: what the
  loop can reach at best on this core.
- *cfpred loop*: ``PolicyTrainer``'s own episodes (SBX SAC), one gradient step per env step, updated every
  step (``train_freq 1``) or every 4 steps with 4 gradient steps in one JIT-compiled call (``train_freq 4``),
  and with the learner in its own process on a second core (``parallel``, skipped on one core).
- *bare SB3 / SBX SAC on a toy 31-D env*: ``learn()`` of each library on random observations, where no
  simulation costs anything: the price of the update alone.

All rows run one after the other in this process, each but the parallel one on one core; ratios are
taken within the run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cfpred.gvf import GVFQuestions
from cfpred.gvf.model import GVFModel, save
from cfpred.gvf.network import NetworkConfig
from cfpred.rl.config import PolicyTrainConfig
from cfpred.tables import format_table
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


def _bare_library(library: str, steps: int, learning_starts: int, seed: int) -> float:
    """Steps/s of SB3's or SBX's own SAC ``learn()`` on the toy env, timed after the warm-up."""
    import sbx
    import stable_baselines3

    algorithm = stable_baselines3.SAC if library == "sb3" else sbx.SAC
    config = PolicyTrainConfig(gvf="", seed=seed, learning_starts=learning_starts)
    kwargs = config.agent_kwargs()
    if library == "sb3":
        kwargs.pop("n_steps")
        kwargs["policy_kwargs"] = {"net_arch": kwargs["policy_kwargs"]["net_arch"], "optimizer_kwargs": {"fused": True}}
    model = algorithm("MlpPolicy", ToyEnv(), **kwargs)
    model.learn(total_timesteps=learning_starts + 200)  # fill the buffer past learning_starts, compile, warm up
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def _env_alone(gvf_dir: Path, steps: int, seed: int) -> float:
    """Steps/s of the online env (image, GVF forward pass, rewards) under uniform random actions."""
    from cfpred.gvf.model import load
    from cfpred.rl.wrappers import make_online_env

    env = make_online_env(PolicyTrainConfig(gvf=str(gvf_dir)), load(gvf_dir))
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def save_untrained_gvf(directory: Path) -> Path:
    """An untrained GVF of the default questions on 84 x 84 images, saved in ``directory``: the online loop
    costs the same whatever its weights."""
    questions = GVFQuestions()
    save(GVFModel(questions, NetworkConfig(84, 7, 7, questions.num_outputs)), directory)
    return directory


def trainer_steps_per_second(config: PolicyTrainConfig, steps: int, update_seconds: list[float] | None = None) -> float:
    """Env steps/s of ``PolicyTrainer``'s own episodes for ``config``, timed over ``steps`` steps after
    ``config.learning_starts`` and 200 compiling steps (in a scratch run directory); with ``update_seconds``,
    also how long each of the timed steps' calls to the learner's ``update`` kept the loop (appended)."""
    import collections

    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    from cfpred.rl.train import PolicyTrainer

    with tempfile.TemporaryDirectory() as scratch:
        trainer = PolicyTrainer(config, Path(scratch))
        trainer.agent.set_logger(configure(None, [""]))
        window: collections.deque[bool] = collections.deque(maxlen=100)
        bar = tqdm(disable=True)
        while trainer.steps < config.learning_starts + 200:
            trainer._run_episode(window, bar)
        if update_seconds is not None:
            update = trainer.learner.update

            def timed(step: int) -> None:
                start = time.perf_counter()
                update(step)
                update_seconds.append(time.perf_counter() - start)

            trainer.learner.update = timed  # type: ignore[method-assign]
        first, start = trainer.steps, time.perf_counter()
        while trainer.steps < first + steps:
            trainer._run_episode(window, bar)
        rate = (trainer.steps - first) / (time.perf_counter() - start)
        trainer.close()
        return rate


def _cfpred_loop(
    gvf_dir: Path, steps: int, learning_starts: int, seed: int, train_freq: int, parallel: bool = False
) -> float:
    """Steps/s of ``PolicyTrainer``'s episodes on [psi, F] after ``learning_starts`` (and 200 compiling steps)."""
    config = PolicyTrainConfig(
        gvf=str(gvf_dir),
        seed=seed,
        learning_starts=learning_starts,
        steps=10**9,
        train_freq=train_freq,
        gradient_steps=train_freq,
        eval_interval=10**9,
        parallel=parallel,
    )
    return trainer_steps_per_second(config, steps)


def measure(steps: int = 2000, learning_starts: int = 300, seed: int = 0) -> dict[str, Any]:
    """Times every row in this process, one after the other; returns the figures (steps/s).

    Every row but the parallel one runs on the first core of this process's affinity mask with one torch
    and one XLA thread; the parallel row acts there and learns on the second core.
    """
    import os

    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[0]})
    threads = use_available_cores()
    with tempfile.TemporaryDirectory() as scratch:
        save_untrained_gvf(Path(scratch))
        figures = {
            "env_gvf_random_actions": _env_alone(Path(scratch), steps, seed),
            "cfpred_loop_train_freq_1": _cfpred_loop(Path(scratch), steps, learning_starts, seed, 1),
            "cfpred_loop_train_freq_4": _cfpred_loop(Path(scratch), steps, learning_starts, seed, 4),
        }
        if len(cores) > 1:
            os.sched_setaffinity(0, set(cores[:2]))
            figures["cfpred_loop_parallel"] = _cfpred_loop(
                Path(scratch), steps, learning_starts, seed, 4, parallel=True
            )
            os.sched_setaffinity(0, {cores[0]})
            use_available_cores()  # closing the parallel trainer gave back both cores and 2 torch threads
    figures["sb3_sac_toy"] = _bare_library("sb3", steps, learning_starts, seed)
    figures["sbx_sac_toy"] = _bare_library("sbx", steps, learning_starts, seed)
    return {"threads": threads, "steps": steps, **figures}


ROWS = {
    "env_gvf_random_actions": "env + GVF [psi, F] + reward, random actions (the limit)",
    "cfpred_loop_train_freq_1": "cfpred loop, SBX SAC, 1 gradient step every step",
    "cfpred_loop_train_freq_4": "cfpred loop, SBX SAC, 4 gradient steps every 4 steps",
    "cfpred_loop_parallel": "cfpred loop, SBX SAC, 4 gradient steps every 4 steps, learner on core 2",
    "sb3_sac_toy": "bare SB3 SAC (PyTorch) on a toy 31-D env",
    "sbx_sac_toy": "bare SBX SAC (JAX) on a toy 31-D env",
}


def report(figures: dict[str, Any]) -> str:
    """The benchmark table: steps/s and the ratio to the env + GVF limit."""
    limit = figures["env_gvf_random_actions"]
    rows = [[label, figures[key], figures[key] / limit] for key, label in ROWS.items() if key in figures]
    return (
        f"Online env steps/s, {figures['threads']} thread per process, {figures['steps']} timed steps per row, "
        "update-to-data ratio 1\n" + format_table(["run", "steps/s", "ratio to the limit"], rows)
    )
