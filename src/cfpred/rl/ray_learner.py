"""The learner on another host: the gradient steps in a Ray actor, the env loop where the robot is.

A real-robot run has two computers' worth of work: the actor must hold 30 Hz beside the arm, the learner
wants a GPU. ``RayLearner`` keeps the protocol of :class:`~cfpred.rl.learners.RemoteLearner` (lag 1: the
loop acts with the answer to update ``k - 1`` after asking for update ``k``) over Ray instead of a pipe:
transitions go to the actor with each update, the actor's parameters come back. Ray runs one caller's
calls on an actor in the order they were made, so a run is as deterministic as ``--parallel``, and, with
the learner held to one thread as the child process is, gives the same policy bit for bit.

The learner runs where the cluster has the :data:`LEARNER_RESOURCE` resource (``ray start --address HEAD
--resources '{"cfpred_learner": 1}'`` on the learner's host), anywhere with a free CPU otherwise. A
checkpoint holds the learner's files as the child process writes them: the actor sends their bytes to
the loop, which writes them into the run's own checkpoint, so ``--resume`` needs no file on the learner's
host. When the learner is gone (its host or process died, or it stopped answering within
:data:`ANSWER_TIMEOUT`), :class:`LearnerLost` ends the run; the trainer's close stops the arm.
"""

from __future__ import annotations

import collections
import logging
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cfpred.rl.agents import actor_bytes, build_agent, set_actor, vector_size
from cfpred.rl.learners import (
    SpacesEnv,
    Transition,
    add_transition,
    load_learner_files,
    save_learner_files,
    train_agent,
)

if TYPE_CHECKING:
    from cfpred.rl.agents import Agent
    from cfpred.rl.config import PolicyTrainConfig

logger = logging.getLogger(__name__)

LEARNER_RESOURCE = "cfpred_learner"
"""The Ray resource that marks the learner's host."""
ANSWER_TIMEOUT = 600.0
"""Seconds the loop waits for an update's answer before it counts the learner as gone (the first update
compiles the networks: tens of seconds on a CPU)."""
CHECKPOINT_FILES = ("learner.msgpack", "replay_buffer.pkl", "numpy_rng.pkl")
"""The learner's part of a checkpoint (:func:`cfpred.rl.learners.save_learner_files`)."""


class LearnerLost(RuntimeError):
    """The Ray learner is gone: its host or process died, or it stopped answering."""


class LearnerActor:
    """The Ray actor: an agent of its own built from the run's config, trained on the transitions it is sent.

    Args:
        config: The run's configuration (the agent is built with its seed, as the loop's is).
        spaces: The observation and action sizes.
    """

    def __init__(self, config: PolicyTrainConfig, spaces: tuple[int, int]) -> None:
        from cfpred.threads import claim_core, use_available_cores

        claim_core()  # one core, one torch and XLA thread: as the child process of --parallel runs
        use_available_cores()
        from stable_baselines3.common.logger import configure

        from cfpred.devices import use_jax_device

        self.config = config
        use_jax_device(config.device)
        self.agent = build_agent(config.algo, SpacesEnv(*spaces), config.agent_kwargs())
        self.agent.set_logger(configure(None, [""]))  # its losses stay on its host unwritten; the loop logs its own

    def where(self) -> tuple[str, str]:
        """The Ray node and the host the learner runs on."""
        import socket

        import ray

        return ray.get_runtime_context().get_node_id(), socket.gethostname()

    def add(self, transitions: list[Transition]) -> None:
        """Stores transitions without an update (before a checkpoint)."""
        for transition in transitions:
            add_transition(self.agent, transition)

    def train(self, step: int, transitions: list[Transition]) -> bytes:
        """Stores the transitions, runs the update due at ``step`` and answers with the actor's parameters."""
        self.add(transitions)
        train_agent(self.agent, self.config, step)
        return actor_bytes(self.agent)

    def save(self) -> dict[str, bytes]:
        """The learner's checkpoint files, by name."""
        with tempfile.TemporaryDirectory() as scratch:
            save_learner_files(self.agent, Path(scratch))
            return {name: (Path(scratch) / name).read_bytes() for name in CHECKPOINT_FILES}

    def load(self, files: dict[str, bytes]) -> bytes:
        """Restores the files :meth:`save` gave; answers with the restored actor's parameters."""
        with tempfile.TemporaryDirectory() as scratch:
            for name, data in files.items():
                (Path(scratch) / name).write_bytes(data)
            load_learner_files(self.agent, Path(scratch))
        return actor_bytes(self.agent)


class RayLearner:
    """Gradient steps in a Ray actor, on the host with :data:`LEARNER_RESOURCE` if the cluster has one;
    the loop acts one update behind (lag 1).

    Args:
        agent: The acting agent (its actor is replaced by each answer; its buffer is not used).
        config: The run's configuration; ``config.learner_address`` names the cluster (``local``: start one
            in this process).

    Raises:
        LearnerLost: no cluster answers at the address.
    """

    lag = 1

    def __init__(self, agent: Agent, config: PolicyTrainConfig) -> None:
        import ray

        self.agent, self.config = agent, config
        self._started_ray = not ray.is_initialized()
        if self._started_ray:
            address = None if config.learner_address == "local" else config.learner_address
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
            except (ConnectionError, RuntimeError) as error:
                raise LearnerLost(f"no Ray cluster answers at {config.learner_address}: {error}") from error
        placed = {LEARNER_RESOURCE: 1.0} if ray.cluster_resources().get(LEARNER_RESOURCE) else {}
        remote: Any = ray.remote(num_cpus=1, resources=placed, max_restarts=0)(LearnerActor)
        spaces = (vector_size(agent.observation_space), vector_size(agent.action_space))
        self.actor: Any = remote.remote(config, spaces)
        self.node, host = self._get(self.actor.where.remote())  # the learner is built and placed, or this fails
        logger.info("the learner runs on Ray node %s (host %s)", self.node[:12], host)
        self.pending: collections.deque[Any] = collections.deque()  # answers owed, oldest first
        self.unsent: list[Transition] = []

    def _get(self, reference: Any) -> Any:
        """The result of a call on the actor, or :class:`LearnerLost`."""
        import ray

        try:
            return ray.get(reference, timeout=ANSWER_TIMEOUT)
        except (ray.exceptions.RayActorError, ray.exceptions.GetTimeoutError) as error:
            raise LearnerLost(
                f"the learner on Ray ({self.config.learner_address}) is gone ({type(error).__name__}): the run "
                "stops here (a robot's arm is stopped as its env closes)"
            ) from error

    def add(self, transition: Transition) -> None:
        """Keeps one transition; it goes to the actor with the next update (one call per update)."""
        self.unsent.append(transition)

    def update(self, step: int) -> None:
        """Asks for the update at ``step``; takes up the answer to the one before (waiting only if it is late)."""
        self.pending.append(self.actor.train.remote(step, self.unsent))
        self.unsent = []
        while len(self.pending) > self.lag:
            set_actor(self.agent, self._get(self.pending.popleft()))

    def save(self, directory: Path) -> None:
        """Writes the learner's files into the checkpoint ``directory``, and how many answers are owed."""
        if self.unsent:
            self.actor.add.remote(self.unsent)
            self.unsent = []
        for name, data in self._get(self.actor.save.remote()).items():
            (directory / name).write_bytes(data)
        (directory / "outstanding.json").write_text(str(len(self.pending)))

    def load(self, directory: Path) -> None:
        """Restores the learner's files from ``directory``; an answer still owed at the checkpoint is its
        current actor."""
        import ray

        files = {name: (directory / name).read_bytes() for name in CHECKPOINT_FILES}
        restored = ray.put(self._get(self.actor.load.remote(files)))
        outstanding_file = directory / "outstanding.json"
        owed = int(outstanding_file.read_text()) if outstanding_file.is_file() else 0
        self.pending = collections.deque([restored] * owed)

    def close(self) -> None:
        """Stops the actor, and Ray if this learner started it."""
        import ray

        if ray.is_initialized():
            ray.kill(self.actor)
            if self._started_ray:
                ray.shutdown()
