"""GVF questions: a prediction demon tau, a cumulant c and discounts gamma.

The paper's defaults: c_t is the 6-D ``relative_pose`` (target in the end-effector frame), tau(a_t | s_t)
= N(a_{t-1}, 0.0025 I) in the normalised action space ("keep doing what you did, with a little noise"),
gammas (0, 0.5, 0.9, 0.95), so psi_t has 24 entries. Entry ``g * cumulant_dim + j`` of psi predicts
component j of the cumulant at discount ``gammas[g]`` (gamma-major).

The cumulant of transition t is the named info of the state it leads to, c_t = info_{t+1}[cumulant_key],
so even the gamma = 0 prediction is counterfactual: where the target will be after one more step of tau.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Protocol

import numpy as np
import torch


class Demon(Protocol):
    """A prediction demon: a target policy conditioned on the previous action."""

    def log_prob(self, actions: torch.Tensor, prev_actions: torch.Tensor) -> torch.Tensor:
        """Log-density of each action (B, d) given the previous actions (B, d); returns (B,)."""

    def sample(self, prev_action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One action given the previous one."""

    def to_config(self) -> dict[str, Any]:
        """A JSON-serialisable description, read back by :func:`demon_from_config`."""


@dataclasses.dataclass(frozen=True)
class PreviousActionGaussianDemon:
    """tau(a_t | s_t) = N(a_{t-1}, std^2 I): continue the previous action with a little noise.

    Attributes:
        std: Standard deviation per action component (the paper: sqrt(0.0025) = 0.05).
    """

    std: float = 0.05

    def __post_init__(self) -> None:
        if not self.std > 0:
            raise ValueError(f"demon std must be positive, got {self.std}")

    def log_prob(self, actions: torch.Tensor, prev_actions: torch.Tensor) -> torch.Tensor:
        """Diagonal Gaussian log-density around the previous action."""
        z = (actions - prev_actions) / self.std
        dim = actions.shape[-1]
        return -0.5 * (z**2).sum(-1) - dim * (math.log(self.std) + 0.5 * math.log(2 * math.pi))

    def sample(self, prev_action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The previous action plus Gaussian noise (the env clips it to the action box)."""
        return prev_action + rng.normal(0.0, self.std, size=np.shape(prev_action))

    def to_config(self) -> dict[str, Any]:
        """``{"type": "previous_action_gaussian", "std": ...}``."""
        return {"type": "previous_action_gaussian", "std": self.std}


DEMON_TYPES: dict[str, type] = {"previous_action_gaussian": PreviousActionGaussianDemon}
"""Demon classes by config name; register a new demon here to make it loadable from a model directory."""


def demon_from_config(config: dict[str, Any]) -> Demon:
    """Builds a demon from :meth:`Demon.to_config` output."""
    kind = config.get("type")
    if kind not in DEMON_TYPES:
        raise ValueError(f"unknown demon type {kind!r}; known: {sorted(DEMON_TYPES)}")
    return DEMON_TYPES[kind](**{k: v for k, v in config.items() if k != "type"})


@dataclasses.dataclass(frozen=True)
class GVFQuestions:
    """The set of GVF questions answered by one model.

    Attributes:
        gammas: Discounts, each in [0, 1).
        cumulant_key: Info key (observation-indexed in the dataset) whose next-state value is the cumulant.
        cumulant_dim: Length of the cumulant vector.
        demon: The prediction demon tau.
    """

    gammas: tuple[float, ...] = (0.0, 0.5, 0.9, 0.95)
    cumulant_key: str = "relative_pose"
    cumulant_dim: int = 6
    demon: Demon = PreviousActionGaussianDemon()

    def __post_init__(self) -> None:
        if not self.gammas or any(not 0.0 <= g < 1.0 for g in self.gammas):
            raise ValueError(f"gammas must be a non-empty tuple of values in [0, 1), got {self.gammas}")
        if self.cumulant_dim < 1:
            raise ValueError(f"cumulant_dim must be >= 1, got {self.cumulant_dim}")
        object.__setattr__(self, "gammas", tuple(float(g) for g in self.gammas))

    @property
    def num_outputs(self) -> int:
        """Length of psi: one entry per (gamma, cumulant component)."""
        return len(self.gammas) * self.cumulant_dim

    def output_gammas(self) -> np.ndarray:
        """The discount of each psi entry (num_outputs,)."""
        return np.repeat(np.array(self.gammas), self.cumulant_dim)

    def to_config(self) -> dict[str, Any]:
        """A JSON-serialisable description."""
        return {
            "gammas": list(self.gammas),
            "cumulant_key": self.cumulant_key,
            "cumulant_dim": self.cumulant_dim,
            "demon": self.demon.to_config(),
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> GVFQuestions:
        """Inverse of :meth:`to_config`."""
        return cls(
            gammas=tuple(config["gammas"]),
            cumulant_key=config["cumulant_key"],
            cumulant_dim=int(config["cumulant_dim"]),
            demon=demon_from_config(config["demon"]),
        )
