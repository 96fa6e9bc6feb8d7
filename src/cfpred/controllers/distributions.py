"""Action distributions on the normalised action box [-1, 1]^d, with exact log-densities.

Controllers describe what they would do as one of these, so that datasets can record the behaviour
policy's log-density (for evaluation: the GVF learner treats the behaviour policy as unknown).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_erf = np.vectorize(math.erf, otypes=[float])


def _normal_cdf(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + _erf(x / math.sqrt(2.0)))


@dataclasses.dataclass(frozen=True)
class BoxActionDistribution:
    """Mixture ``w * Uniform(B) + (1 - w) * TruncatedNormal(mean, diag(std^2))`` on the box B = [-b, b]^d.

    The truncated normal has independent components, each renormalised to [-b, b], so every draw is a
    valid action and the density is exact (no clipping mass at the bounds).

    Attributes:
        mean: Centre of the normal component (d,), inside the box.
        std: Standard deviation of the normal component, scalar or (d,), > 0.
        uniform_weight: Probability w of drawing from the uniform component, in [0, 1].
        bound: Half-width b of the box, in (0, 1] (the normalised action space is b = 1).
    """

    mean: np.ndarray
    std: float | np.ndarray
    uniform_weight: float = 0.0
    bound: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.bound <= 1:
            raise ValueError(f"bound must be in (0, 1], got {self.bound!r}")
        mean = np.asarray(self.mean, dtype=float)
        if mean.ndim != 1 or np.any(np.abs(mean) > self.bound) or not np.all(np.isfinite(mean)):
            raise ValueError(f"mean must be a finite vector inside [-{self.bound}, {self.bound}], got {self.mean!r}")
        std = np.broadcast_to(np.asarray(self.std, dtype=float), mean.shape)
        if np.any(~np.isfinite(std)) or np.any(std <= 0):
            raise ValueError(f"std must be positive and finite, got {self.std!r}")
        if not 0.0 <= self.uniform_weight <= 1.0:
            raise ValueError(f"uniform_weight must be in [0, 1], got {self.uniform_weight!r}")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)

    @property
    def dim(self) -> int:
        """Action dimension."""
        return self.mean.shape[0]

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Draws one action (float64) by rejection per component, which accepts >= 30% for std <= bound."""
        if rng.random() < self.uniform_weight:
            return rng.uniform(-self.bound, self.bound, self.dim)
        std = np.asarray(self.std)  # (d,) since __post_init__
        action = rng.normal(self.mean, std)
        outside = np.abs(action) > self.bound
        while outside.any():
            action[outside] = rng.normal(self.mean[outside], std[outside])
            outside = np.abs(action) > self.bound
        return action

    def log_prob(self, action: np.ndarray) -> float:
        """Log-density of an action; ``-inf`` outside the box."""
        action = np.asarray(action, dtype=float)
        if action.shape != self.mean.shape:
            raise ValueError(f"action must have shape {self.mean.shape}, got {action.shape}")
        if np.any(np.abs(action) > self.bound):
            return -math.inf
        log_uniform = -self.dim * math.log(2.0 * self.bound)
        z = (action - self.mean) / self.std
        mass = _normal_cdf((self.bound - self.mean) / self.std) - _normal_cdf((-self.bound - self.mean) / self.std)
        log_normal = float(np.sum(-0.5 * z**2 - _LOG_SQRT_2PI - np.log(self.std) - np.log(mass)))
        if self.uniform_weight == 0.0:
            return log_normal
        if self.uniform_weight == 1.0:
            return log_uniform
        return float(
            np.logaddexp(math.log(self.uniform_weight) + log_uniform, math.log1p(-self.uniform_weight) + log_normal)
        )
