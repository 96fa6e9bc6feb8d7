"""VICE's online success classifier (Fu et al. 2018, "Variational inverse control with events"; as R3L,
Zhu et al. 2020, uses it): the learned reward of ``--reward vice``.

A classifier D(s) on the policy's state vector s (what the replay buffer stores) tells success states from
the states the policy visits. Positives: the states in which the offline runs succeeded (the prior data's
terminal next states); negatives: next states drawn from the replay buffer. Every ``vice_interval`` env
steps (``PolicyTrainConfig``) after the warm-up it takes :data:`VICE_STEPS` minibatch steps, and then every
reward in the replay buffer is relabelled with the new classifier: log D(s') on steps without success (at
most 0, as the other rewards' per-step costs), the success reward on success. The relabelling needs the
buffer in this process, so VICE runs with the synchronous learner (``PolicyTrainConfig`` refuses
``parallel``).
"""

from __future__ import annotations

import copy
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from cfpred.seeding import stream_seed

if TYPE_CHECKING:
    from stable_baselines3.common.buffers import ReplayBuffer

VICE_STEPS = 50
"""Minibatch steps per classifier update."""
VICE_BATCH = 128
"""Positives and negatives per minibatch (each)."""
VICE_MAX_LOGIT = 10.0
"""Clamp of the classifier's logit, so that the reward log D(s) stays in [-10, 0]."""
CHECKPOINT_FILE = "vice.pt"


class SuccessClassifier:
    """D(s) = sigmoid(MLP(s)) on state vectors, with its optimiser and minibatch generator.

    Args:
        state_dim: Length of the policy's state vector.
        seed: The run's seed (the classifier's initialisation and minibatches are its ``vice`` streams).
        hidden: Width of the two hidden layers.
        learning_rate: Adam's step size.
    """

    def __init__(self, state_dim: int, seed: int, hidden: int = 64, learning_rate: float = 3e-4) -> None:
        self.state_dim = state_dim
        generator = torch.Generator().manual_seed(stream_seed(seed, "vice-init"))
        self.network = nn.Sequential(
            nn.Linear(state_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1)
        )
        with torch.no_grad():
            for parameter in self.network.parameters():
                bound = 1.0 / np.sqrt(parameter.shape[-1])
                parameter.uniform_(-bound, bound, generator=generator)
        self.optimiser = torch.optim.Adam(self.network.parameters(), lr=learning_rate)
        self.rng = np.random.default_rng(stream_seed(seed, "vice-minibatches"))

    @torch.no_grad()
    def log_success(self, states: np.ndarray) -> np.ndarray:
        """log D(s) of one state (D,) or a batch (B, D), float32, in [-VICE_MAX_LOGIT, 0]."""
        batch = torch.as_tensor(np.asarray(states, dtype=np.float32)).reshape(-1, self.state_dim)
        logits = self.network(batch)[:, 0].clamp(-VICE_MAX_LOGIT, VICE_MAX_LOGIT)
        values = nn.functional.logsigmoid(logits).numpy()
        return values.reshape(np.shape(states)[:-1])

    def fit(self, positives: np.ndarray, negatives: np.ndarray, steps: int) -> float:
        """``steps`` class-balanced binary cross-entropy steps; returns the last loss."""
        labels = torch.cat([torch.ones(VICE_BATCH), torch.zeros(VICE_BATCH)])
        loss = torch.zeros(())
        for _ in range(steps):
            rows = (
                self.rng.integers(len(positives), size=VICE_BATCH),
                self.rng.integers(len(negatives), size=VICE_BATCH),
            )
            batch = torch.as_tensor(np.concatenate([positives[rows[0]], negatives[rows[1]]]), dtype=torch.float32)
            loss = nn.functional.binary_cross_entropy_with_logits(self.network(batch)[:, 0], labels)
            self.optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()
        return float(loss.detach())

    def state(self) -> dict[str, Any]:
        """Everything that decides the classifier's future: weights, optimiser, minibatch generator (a copy,
        so that training on does not change it)."""
        return copy.deepcopy(
            {
                "network": self.network.state_dict(),
                "optimiser": self.optimiser.state_dict(),
                "rng": self.rng.bit_generator.state,
            }
        )

    def restore(self, state: dict[str, Any]) -> None:
        """Restores :meth:`state`."""
        self.network.load_state_dict(state["network"])
        self.optimiser.load_state_dict(state["optimiser"])
        self.rng.bit_generator.state = state["rng"]


class OnlineVice:
    """VICE's schedule in a training run: the success examples, the classifier's updates and the relabelling.

    Args:
        classifier: The classifier the run's reward providers read (train and evaluation envs alike).
        success_reward: The reward of a success step (kept by the relabelling).
        learning_starts: The warm-up; the first update comes at the first interval after it.
        interval: Env steps between updates.
    """

    def __init__(
        self, classifier: SuccessClassifier, success_reward: float, learning_starts: int, interval: int
    ) -> None:
        self.classifier = classifier
        self.success_reward = success_reward
        self.learning_starts = learning_starts
        self.interval = interval
        self.positives: np.ndarray | None = None

    def set_success_examples(self, states: np.ndarray) -> None:
        """The positives: states of success (from the prior data).

        Raises:
            ValueError: there are none.
        """
        if len(states) == 0:
            raise ValueError("VICE needs examples of success: the prior data hold no successful run")
        self.positives = np.asarray(states, dtype=np.float32)

    def after_step(self, step: int, buffer: ReplayBuffer) -> float | None:
        """Updates the classifier and relabels ``buffer`` when ``step`` is due; returns the loss, or None."""
        if step < self.learning_starts or step % self.interval != 0:
            return None
        if self.positives is None:
            raise RuntimeError("VICE's success examples were never set (they come from the prior data)")
        size = buffer.buffer_size if buffer.full else buffer.pos
        next_states = buffer.next_observations[:size, 0]
        loss = self.classifier.fit(self.positives, next_states, VICE_STEPS)
        success = (buffer.dones[:size, 0] > 0) & (buffer.timeouts[:size, 0] == 0)
        buffer.rewards[:size, 0] = np.where(success, self.success_reward, self.classifier.log_success(next_states))
        return loss

    def save(self, directory: Path) -> None:
        """Writes the classifier's state and the success examples into ``directory`` (a checkpoint)."""
        buffer = io.BytesIO()
        positives = None if self.positives is None else torch.from_numpy(self.positives)
        torch.save({"classifier": self.classifier.state(), "positives": positives}, buffer)
        (Path(directory) / CHECKPOINT_FILE).write_bytes(buffer.getvalue())

    def load(self, directory: Path) -> None:
        """Restores what :meth:`save` wrote.

        Raises:
            ValueError: the checkpoint has no VICE state.
        """
        path = Path(directory) / CHECKPOINT_FILE
        if not path.is_file():
            raise ValueError(f"{directory} has no {CHECKPOINT_FILE}: not a checkpoint of a VICE run")
        state = torch.load(path, weights_only=True)
        self.classifier.restore(state["classifier"])
        self.positives = None if state["positives"] is None else state["positives"].numpy()
