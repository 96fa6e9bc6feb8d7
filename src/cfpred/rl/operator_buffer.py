"""A replay buffer that keeps the operator's transitions apart in its sampling: a fixed share of every
minibatch comes from them, as HIL-SERL samples its demonstration buffer beside the online one (RLPD's
symmetric sampling: half of each batch from each).

An operator's correction is a handful of steps among thousands of the policy's; sampled uniformly with the
rest it reaches the critic as rarely as any other step, and the policy learns little from it. Marking the
operator's transitions in the one buffer (``infos[0]["operator"]`` at ``add``) and drawing
``operator_fraction`` of each sample from the marked ones gives them that share of every gradient step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class OperatorReplayBuffer(ReplayBuffer):
    """SB3's replay buffer with each transition marked as the operator's or the policy's, and
    ``operator_fraction`` of every sample drawn uniformly from the operator's.

    The operator's rows are spread evenly over the sample (every second row at one half), so that each of the
    minibatches SBX cuts from one sample for its gradient steps has that share. Until the operator has acted,
    and with a fraction of 0, sampling is SB3's own, draw for draw. The operator's transitions live in the
    ring with the others (HIL-SERL keeps a second buffer): one that wraps overwrites them too; cfpred's
    buffer (``PolicyTrainConfig.buffer_size``, 200k) holds a 100k-step run and its prior data whole.

    Args:
        *args: SB3's ``ReplayBuffer`` arguments (``buffer_size``, the spaces, ...).
        operator_fraction: The share of each sample from the operator's transitions, in [0, 1)
            (``PolicyTrainConfig.operator_fraction``).
        **kwargs: SB3's ``ReplayBuffer`` keyword arguments.

    Raises:
        ValueError: a fraction outside [0, 1), or ``optimize_memory_usage`` (its sampling skips one index
            that this buffer's does not know of).
    """

    def __init__(self, *args: Any, operator_fraction: float, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if not 0 <= operator_fraction < 1:
            raise ValueError(f"operator_fraction must be in [0, 1), got {operator_fraction!r}")
        if self.optimize_memory_usage:
            raise ValueError("the operator's replay buffer does not support optimize_memory_usage")
        self.operator_fraction = operator_fraction
        self.operator = np.zeros((self.buffer_size, self.n_envs), dtype=bool)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Stores one step of each env, marked by ``infos[i].get("operator")``."""
        self.operator[self.pos] = [bool(info.get("operator", False)) for info in infos]
        super().add(obs, next_obs, action, reward, done, infos)

    def operator_count(self) -> int:
        """How many of the stored transitions are the operator's."""
        return int(self.operator[: self.size()].sum())

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """``batch_size`` transitions, ``round(batch_size * operator_fraction)`` of them the operator's
        (uniform among those, spread evenly over the sample) once any are stored; the rest uniform over all."""
        marked = np.flatnonzero(self.operator[: self.size(), 0])
        count = round(batch_size * self.operator_fraction) if len(marked) else 0
        if count == 0:
            return super().sample(batch_size, env)
        rows = np.random.randint(0, self.size(), size=batch_size)
        slots = (np.arange(count) * batch_size) // count
        rows[slots] = marked[np.random.randint(0, len(marked), size=count)]
        return self._get_samples(rows, env)
