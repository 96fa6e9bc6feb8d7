"""Where the gradient steps run: in the acting process (``LocalLearner``) or in a process of their own on
another core (``RemoteLearner``), behind one interface.

The training loop (``cfpred.rl.train``) hands every transition to ``add`` and calls ``update(step)`` every
``train_freq`` steps. A learner answers each update with the actor's new parameters, and the loop acts
with the answer to update ``k - lag`` after asking for update ``k``:

- ``LocalLearner`` (lag 0) trains at once, in the loop's process: the synchronous mode.
- ``RemoteLearner`` (lag 1) trains in a child process while the loop plays the next ``train_freq`` steps
  with the parameters of the update before (as SERL's actor and learner do, over a pipe). The loop never
  waits for a gradient step unless the learner falls more than one update behind.

Both are deterministic: the lag is fixed by the protocol, not by timing, so a remote run is the same on
every repetition, and differs from a local run only by acting one update later.
"""

from __future__ import annotations

import collections
import multiprocessing
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import gymnasium as gym
import numpy as np

from cfpred.rl.agents import (
    actor_bytes,
    build_agent,
    load_learner,
    load_replay_buffer,
    replay_buffer,
    save_learner,
    save_replay_buffer,
    set_actor,
)

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    from cfpred.rl.agents import Agent
    from cfpred.rl.config import PolicyTrainConfig


class Transition(NamedTuple):
    """One step as the replay buffer stores it."""

    observation: np.ndarray
    next_observation: np.ndarray
    action: np.ndarray
    reward: float
    terminated: bool
    truncated: bool
    operator: bool = False
    """Whether the action was the operator's (an intervention), which :mod:`cfpred.rl.operator_buffer` samples
    apart."""


def add_transition(agent: Agent, transition: Transition) -> None:
    """Adds one transition to the agent's replay buffer; a truncation (time limit) still bootstraps."""
    replay_buffer(agent).add(
        transition.observation[None],
        transition.next_observation[None],
        transition.action[None],
        np.array([transition.reward]),
        np.array([transition.terminated or transition.truncated]),
        [{"TimeLimit.truncated": transition.truncated and not transition.terminated, "operator": transition.operator}],
    )


def train_agent(agent: Agent, config: PolicyTrainConfig, step: int) -> None:
    """The update due at env step ``step``: ``gradient_steps`` gradient steps once warm-up is over."""
    if step >= config.learning_starts:
        agent.num_timesteps = step
        agent.train(gradient_steps=config.gradient_steps, batch_size=config.batch_size)


def _save_numpy_rng(path: Path) -> None:
    """NumPy's global generator, which SB3's replay buffer samples from (SBX seeds it)."""
    import pickle

    path.write_bytes(pickle.dumps(np.random.get_state()))


def _load_numpy_rng(path: Path) -> None:
    import pickle

    np.random.set_state(pickle.loads(path.read_bytes()))


def save_learner_files(agent: Agent, directory: Path) -> None:
    """The learner's part of a checkpoint: networks and optimisers, replay buffer, NumPy's global generator."""
    save_learner(agent, directory / "learner.msgpack")
    save_replay_buffer(agent, directory / "replay_buffer.pkl")
    _save_numpy_rng(directory / "numpy_rng.pkl")


def load_learner_files(agent: Agent, directory: Path) -> None:
    """Restores what :func:`save_learner_files` wrote."""
    load_learner(agent, directory / "learner.msgpack")
    load_replay_buffer(agent, directory / "replay_buffer.pkl")
    _load_numpy_rng(directory / "numpy_rng.pkl")


class LocalLearner:
    """Gradient steps in the acting process, at once: the loop acts with the parameters of the last update."""

    lag = 0

    def __init__(self, agent: Agent, config: PolicyTrainConfig) -> None:
        self.agent, self.config = agent, config

    def add(self, transition: Transition) -> None:
        """Stores one transition."""
        add_transition(self.agent, transition)

    def update(self, step: int) -> None:
        """Trains; the acting agent is the training agent, so it has the new parameters at once."""
        train_agent(self.agent, self.config, step)

    def save(self, directory: Path) -> None:
        """Writes the learner's checkpoint files into ``directory``."""
        save_learner_files(self.agent, directory)

    def load(self, directory: Path) -> None:
        """Restores the learner's checkpoint files from ``directory``."""
        load_learner_files(self.agent, directory)

    def close(self) -> None:
        """Nothing to stop."""


def _learner_process(
    config: PolicyTrainConfig, spaces: tuple[int, int], core: int | None, tensorboard: str, connection: Connection
) -> None:
    """The child process: an agent of its own, serving ``add`` / ``train`` / ``save`` / ``load`` / ``stop``."""
    if core is not None:
        os.sched_setaffinity(0, {core})
    from cfpred.threads import use_available_cores

    use_available_cores()  # before JAX starts: one XLA thread on the learner's core
    from stable_baselines3.common.logger import configure

    from cfpred.devices import use_jax_device

    use_jax_device(config.device)
    agent = build_agent(config.algo, SpacesEnv(*spaces), config.agent_kwargs())
    logging = False  # the logger makes its directory: not before the first update, once the run directory is made
    while True:
        command, argument = connection.recv()
        if command == "add":
            for transition in argument:
                add_transition(agent, transition)
        elif command == "train":
            step, transitions = argument
            for transition in transitions:
                add_transition(agent, transition)
            if not logging:
                agent.set_logger(configure(tensorboard, ["tensorboard"]))
                logging = True
            train_agent(agent, config, step)
            if step % (100 * config.train_freq) == 0:
                agent.logger.dump(step)
            connection.send(("params", actor_bytes(agent)))
        elif command == "save":
            save_learner_files(agent, Path(argument))
            connection.send(("saved", None))
        elif command == "load":
            load_learner_files(agent, Path(argument))
            connection.send(("params", actor_bytes(agent)))
        elif command == "stop":
            connection.close()
            return


class SpacesEnv(gym.Env):
    """The online env's spaces without the env: all that an agent in the learner process needs to be built.

    The learner trains on the transitions it is sent and never resets or steps this env.
    """

    def __init__(self, observation_size: int, action_size: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (observation_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (action_size,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        """Never called: the learner process has no env."""
        raise RuntimeError("the learner process never resets an env")

    def step(self, action: Any) -> Any:
        """Never called: the learner process has no env."""
        raise RuntimeError("the learner process never steps an env")


class RemoteLearner:
    """Gradient steps in a child process on another core; the loop acts one update behind (lag 1).

    The child is started before the acting agent is built, so that the two processes build their agents
    (JAX's compilations, 6-8 s for CrossQ) at the same time on their two cores.

    Args:
        build_agent: Builds the acting agent (its actor is replaced by each answer; its buffer is not used),
            :attr:`agent`.
        spaces: The sizes of the env's observation and action vectors.
        config: The run's configuration (the child builds its agent from it, with the same seed).
        learner_core: The core to pin the child to (None: the parent's mask).
        tensorboard: Where the child writes its losses.
    """

    lag = 1

    def __init__(
        self,
        build_agent: Callable[[], Agent],
        spaces: tuple[int, int],
        config: PolicyTrainConfig,
        learner_core: int | None,
        tensorboard: Path,
    ) -> None:
        self.config = config
        context = multiprocessing.get_context("spawn")  # JAX and torch are not fork-safe
        self.connection, child = context.Pipe()
        self.process = context.Process(
            target=_learner_process,
            daemon=True,
            name="cfpred-learner",
            args=(config, spaces, learner_core, str(tensorboard), child),
        )
        self.process.start()
        child.close()
        self.agent = build_agent()
        self.answers: collections.deque[bytes] = collections.deque()
        self.outstanding = 0
        self.unsent: list[Transition] = []

    def _receive(self) -> tuple[str, Any]:
        try:
            return self.connection.recv()
        except (EOFError, OSError) as error:
            raise RuntimeError(f"the learner process stopped (exit code {self.process.exitcode})") from error

    def add(self, transition: Transition) -> None:
        """Keeps one transition; it goes to the child with the next update (one message per update)."""
        self.unsent.append(transition)

    def update(self, step: int) -> None:
        """Asks for the update at ``step``; takes up the answer to the one before (waiting only if it is late)."""
        self.connection.send(("train", (step, self.unsent)))
        self.unsent = []
        self.outstanding += 1
        while self.outstanding > self.lag:
            if not self.answers:
                kind, data = self._receive()
                assert kind == "params", kind
                self.answers.append(data)
            set_actor(self.agent, self.answers.popleft())
            self.outstanding -= 1

    def save(self, directory: Path) -> None:
        """The child writes its files; answers that arrive meanwhile are kept for their turn."""
        if self.unsent:
            self.connection.send(("add", self.unsent))
            self.unsent = []
        self.connection.send(("save", str(directory)))
        while True:
            kind, data = self._receive()
            if kind == "saved":
                break
            self.answers.append(data)
        (directory / "outstanding.json").write_text(str(self.outstanding))

    def load(self, directory: Path) -> None:
        """The child restores its files; an answer still owed at the checkpoint is its current actor."""
        self.connection.send(("load", str(directory)))
        _, data = self._receive()
        outstanding_file = directory / "outstanding.json"
        self.outstanding = int(outstanding_file.read_text()) if outstanding_file.is_file() else 0
        self.answers = collections.deque([data] * self.outstanding)

    def close(self) -> None:
        """Stops the child."""
        if self.process.is_alive():
            self.connection.send(("stop", None))
            self.process.join(timeout=30)
        self.connection.close()
