"""``cfpred train-policy``: SAC (Stable-Baselines3) online on [psi_t, F_t] with the auxiliary reward.

A run directory holds:

| file | what |
|------|------|
| config.json | the full run config: GVF model path and hash, env config, SAC hyper-parameters, seed |
| episodes.csv | one row per training episode: step, success, return, length, success rate of the last 100 |
| eval.csv | periodic deterministic evaluation: step, success rate, mean return |
| tensorboard/ | SB3's scalars plus rollout/success_rate_100 |
| checkpoint/ | model.zip, replay_buffer.pkl, state.json: what ``--resume`` continues from |
| policy.zip, summary.json | the final policy and the figures (``final_success_rate_100``, ``steps_to_50`` ...) |
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from cfpred.gvf.model import load as load_gvf

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3 import SAC

SUCCESS_WINDOW = 100


@dataclasses.dataclass(frozen=True)
class PolicyTrainConfig:
    """Everything that decides a policy-training run (saved as ``config.json``).

    Attributes:
        gvf: Directory of the frozen GVF model.
        steps: Online env steps.
        seed: Seed of SAC, the env's episodes and the evaluation episodes.
        lam: lambda of the auxiliary reward exp(-lambda ||psi||).
        success_reward: Reward on success.
        alpha_offset: Subtracted from alpha on steps without success (see ``AuxiliaryRewardWrapper``).
        auxiliary_reward: False trains on the terminal reward alone, the baseline alpha is measured against.
        action_scale: The policy's unit action as a fraction of the env's (1 rad/s); see
            ``ScaledActionWrapper``. SAC's early, nearly uniform actions at full scale carry the arm out of
            the offline data's states within a few steps, where psi says nothing.
        include_force: Put the joint torques F_t into the state (False: the paper's ablation).
        hidden_sizes: Hidden layers of the actor and both critics; () is the paper's purely linear policy.
        learning_rate: Adam step size of SAC.
        buffer_size: Replay buffer capacity.
        batch_size: SAC minibatch size.
        gamma: Discount of the control task.
        tau: Polyak coefficient of the critics' targets.
        learning_starts: Steps of random actions before updates start.
        target_entropy: The policy entropy SAC's temperature steers to; None is SB3's -dim(actions).
        train_freq: Env steps between SAC updates (one gradient step each).
        eval_interval: Steps between deterministic evaluations.
        eval_episodes: Episodes per evaluation.
        checkpoint_interval: Steps between checkpoints.
        env_kwargs: Extra arguments of the peg-in-hole env.
    """

    gvf: str
    steps: int = 200_000
    seed: int = 0
    lam: float = 0.3
    success_reward: float = 10.0
    alpha_offset: float = 1.0
    auxiliary_reward: bool = True
    action_scale: float = 0.3
    include_force: bool = True
    hidden_sizes: tuple[int, ...] = (64, 64)
    learning_rate: float = 3e-4
    buffer_size: int = 200_000
    batch_size: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    learning_starts: int = 1_000
    target_entropy: float | None = None
    train_freq: int = 1
    eval_interval: int = 10_000
    eval_episodes: int = 10
    checkpoint_interval: int = 10_000
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("steps", "buffer_size", "batch_size", "train_freq", "eval_interval", "eval_episodes",
                     "checkpoint_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.lam > 0:
            raise ValueError(f"lam must be positive, got {self.lam}")
        if not 0 < self.action_scale <= 1:
            raise ValueError(f"action_scale must be in (0, 1], got {self.action_scale}")
        object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))

    def sac_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of Stable-Baselines3's ``SAC`` (after the policy and the env) for this run."""
        return {"learning_rate": self.learning_rate, "buffer_size": self.buffer_size, "batch_size": self.batch_size,
                "gamma": self.gamma, "tau": self.tau, "learning_starts": self.learning_starts,
                "train_freq": self.train_freq, "gradient_steps": 1, "seed": self.seed, "verbose": 0,
                "target_entropy": "auto" if self.target_entropy is None else self.target_entropy,
                # Fused Adam: one kernel per optimiser step instead of a loop over tensors, about 10 % more
                # env steps/s with these small networks (measured side by side on one core).
                "policy_kwargs": {"net_arch": {"pi": list(self.hidden_sizes), "qf": list(self.hidden_sizes)},
                                  "optimizer_kwargs": {"fused": True}}}

    def env_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`cfpred.rl.wrappers.make_counterfactual_env` for this run."""
        return {"include_force": self.include_force, "lam": self.lam, "success_reward": self.success_reward,
                "alpha_offset": self.alpha_offset, "auxiliary_reward": self.auxiliary_reward,
                "action_scale": self.action_scale, **self.env_kwargs}


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def steps_to(threshold: float, episodes: list[dict[str, Any]]) -> int | None:
    """First step at which the success rate of the last 100 episodes reaches ``threshold`` (100 episodes needed)."""
    for row in episodes:
        if row["episode"] >= SUCCESS_WINDOW and row["success_rate_100"] >= threshold:
            return int(row["step"])
    return None


class PolicyTrainer:
    """Builds the env and SAC for a run directory and trains, checkpoints and resumes."""

    def __init__(self, config: PolicyTrainConfig, run_dir: Path) -> None:
        from stable_baselines3 import SAC
        from stable_baselines3.common.monitor import Monitor

        from cfpred.rl.wrappers import make_counterfactual_env

        self.config = config
        self.run_dir = Path(run_dir)
        gvf_dir = Path(config.gvf)
        self.gvf = load_gvf(gvf_dir)
        make = lambda seed: make_counterfactual_env(  # noqa: E731
            self.gvf, seed=seed, **config.env_options())
        self.env = Monitor(make(config.seed))
        self.eval_env = make(config.seed + 1_000_000)
        self.run_config = {
            "config": dataclasses.asdict(config),
            "gvf_model_hash": _file_hash(gvf_dir / "model.pt"),
            "gvf_config": json.loads((gvf_dir / "config.json").read_text())["questions"],
            "observation_size": int(self.env.observation_space.shape[0]),
        }
        self._SAC = SAC
        self.model = SAC("MlpPolicy", self.env, **config.sac_kwargs())
        self.episodes: list[dict[str, Any]] = []
        self.evaluations: list[dict[str, Any]] = []

    # ------------------------------------------------------------------ persistence

    @property
    def checkpoint_dir(self) -> Path:
        """Where the resumable state lives."""
        return self.run_dir / "checkpoint"

    def _write_json(self, path: Path, value: Any) -> None:
        temporary = path.with_name(path.name + ".tmp")
        temporary.write_text(json.dumps(value, indent=2))
        os.replace(temporary, path)

    def _write_csv(self, path: Path, rows: list[dict[str, Any]]) -> None:
        if not rows:
            return
        temporary = path.with_name(path.name + ".tmp")
        with open(temporary, "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        os.replace(temporary, path)

    def save_checkpoint(self) -> None:
        """Model, replay buffer and logs so far, each written whole before it replaces the last."""
        staging = self.run_dir / "checkpoint.tmp"
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        self.model.save(staging / "model.zip")
        self.model.save_replay_buffer(staging / "replay_buffer.pkl")
        self._write_json(staging / "state.json", {"steps": int(self.model.num_timesteps), "episodes": self.episodes,
                                                  "evaluations": self.evaluations})
        shutil.rmtree(self.checkpoint_dir, ignore_errors=True)
        os.replace(staging, self.checkpoint_dir)
        self._write_logs()

    def _write_logs(self) -> None:
        self._write_csv(self.run_dir / "episodes.csv", self.episodes)
        self._write_csv(self.run_dir / "eval.csv", self.evaluations)

    def try_resume(self) -> bool:
        """Continues from the checkpoint if there is one; refuses one of another configuration."""
        if not (self.checkpoint_dir / "state.json").is_file():
            return False
        saved = json.loads((self.run_dir / "config.json").read_text())
        if saved != json.loads(json.dumps(self.run_config)):
            raise ValueError(f"{self.run_dir} holds a run of another configuration; use another --out")
        self.model = self._SAC.load(self.checkpoint_dir / "model.zip", env=self.env)
        self.model.load_replay_buffer(self.checkpoint_dir / "replay_buffer.pkl")
        state = json.loads((self.checkpoint_dir / "state.json").read_text())
        self.episodes, self.evaluations = state["episodes"], state["evaluations"]
        return True

    # ------------------------------------------------------------------ training

    def evaluate(self) -> dict[str, Any]:
        """Deterministic episodes on the evaluation env (seeds fixed per evaluation index)."""
        successes, returns = [], []
        for episode in range(self.config.eval_episodes):
            observation, _ = self.eval_env.reset(seed=self.config.seed + 1_000_000 + episode)
            done, total, info = False, 0.0, {}
            while not done:
                action, _ = self.model.predict(observation, deterministic=True)
                observation, reward, terminated, truncated, info = self.eval_env.step(action)
                total += float(reward)
                done = terminated or truncated
            successes.append(bool(info["is_success"]))
            returns.append(total)
        return {"step": int(self.model.num_timesteps), "success_rate": float(np.mean(successes)),
                "mean_return": float(np.mean(returns))}

    def train(self, resume: bool = False, progress: bool = True) -> dict[str, Any]:
        """Trains to ``config.steps`` (continuing a checkpoint with ``resume``); returns the summary."""
        from stable_baselines3.common.logger import configure

        self.run_dir.mkdir(parents=True, exist_ok=True)
        if (self.run_dir / "config.json").exists() and not resume:
            raise FileExistsError(f"{self.run_dir} already holds a run; pass --resume to continue it")
        if not (resume and self.try_resume()):
            self._write_json(self.run_dir / "config.json", self.run_config)
        self.model.set_logger(configure(str(self.run_dir / "tensorboard"), ["tensorboard"]))
        remaining = self.config.steps - int(self.model.num_timesteps)
        if remaining > 0:
            self.model.learn(total_timesteps=remaining, callback=_Callback(self, progress), reset_num_timesteps=False)
        if not self.evaluations or self.evaluations[-1]["step"] != self.model.num_timesteps:
            self.evaluations.append(self.evaluate())
        self.save_checkpoint()
        self.model.save(self.run_dir / "policy.zip")
        summary = self.summary()
        self._write_json(self.run_dir / "summary.json", summary)
        return summary

    def summary(self) -> dict[str, Any]:
        """The run's figures."""
        last = self.episodes[-SUCCESS_WINDOW:]
        return {
            "steps": int(self.model.num_timesteps),
            "episodes": len(self.episodes),
            "final_success_rate_100": float(np.mean([e["success"] for e in last])) if last else 0.0,
            "steps_to_50": steps_to(0.5, self.episodes),
            "steps_to_80": steps_to(0.8, self.episodes),
            "final_eval_success_rate": self.evaluations[-1]["success_rate"] if self.evaluations else None,
        }


class _Callback(BaseCallback):
    """Records episodes (the paper's success rate of the last 100), evaluates and checkpoints."""

    def __init__(self, trainer: PolicyTrainer, progress: bool) -> None:
        super().__init__()
        self.trainer = trainer
        self.window = collections.deque((e["success"] for e in trainer.episodes[-SUCCESS_WINDOW:]),
                                        maxlen=SUCCESS_WINDOW)
        self.progress = progress
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.trainer.config.steps, initial=int(self.model.num_timesteps), desc="train-policy",
                        unit="step", disable=not self.progress)

    def _on_step(self) -> bool:
        trainer, step = self.trainer, int(self.model.num_timesteps)
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done and "episode" in info:
                self.window.append(bool(info["is_success"]))
                rate = float(np.mean(self.window))
                trainer.episodes.append({"step": step, "episode": len(trainer.episodes) + 1,
                                         "success": bool(info["is_success"]), "return": float(info["episode"]["r"]),
                                         "length": int(info["episode"]["l"]), "success_rate_100": rate})
                self.logger.record("rollout/success_rate_100", rate)
                self.bar.set_postfix(success_100=f"{rate:.2f}")
        if step % trainer.config.eval_interval == 0:
            evaluation = trainer.evaluate()
            trainer.evaluations.append(evaluation)
            self.logger.record("eval/success_rate", evaluation["success_rate"])
        if step % trainer.config.checkpoint_interval == 0:
            trainer.save_checkpoint()
        self.bar.update(1)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def load_finished_run(run_dir: Path, **env_kwargs: Any) -> tuple[PolicyTrainConfig, gym.Env, SAC]:
    """A finished run's config, a fresh env built as its training env was (plus ``env_kwargs``, e.g.
    ``render_mode``), and its final policy.

    Raises:
        FileNotFoundError: the run has no ``policy.zip`` (it has not been trained to the end).
    """
    from stable_baselines3 import SAC

    from cfpred.rl.wrappers import make_counterfactual_env

    run_dir = Path(run_dir)
    if not (run_dir / "policy.zip").is_file():
        raise FileNotFoundError(f"{run_dir} has no policy.zip: train it to the end with `cfpred train-policy` first")
    config = PolicyTrainConfig(**json.loads((run_dir / "config.json").read_text())["config"])
    env = make_counterfactual_env(load_gvf(config.gvf), **config.env_options(), **env_kwargs)
    return config, env, SAC.load(run_dir / "policy.zip")


def train_policy(config: PolicyTrainConfig, run_dir: Path, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Trains (or resumes) a policy run; returns its summary."""
    return PolicyTrainer(config, run_dir).train(resume=resume, progress=progress)
