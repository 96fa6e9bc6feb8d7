"""Importance resampling (Schlegel et al., 2019): draw transitions with probability proportional to rho."""

from __future__ import annotations

import numpy as np


class SumTree:
    """A binary tree of non-negative priorities: O(log N) updates and proportional draws, vectorised.

    Leaves hold the priorities; every inner node holds the sum of its children. Stored in float64.
    """

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.size = size
        self._leaves = 1 << max(1, int(np.ceil(np.log2(size))))  # >= 2 leaves: the root is never a leaf
        self._tree = np.zeros(2 * self._leaves)

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self._tree[1])

    @property
    def priorities(self) -> np.ndarray:
        """All priorities (a view)."""
        return self._tree[self._leaves : self._leaves + self.size]

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Sets the priorities of the given items and refreshes their ancestors."""
        priorities = np.asarray(priorities, dtype=np.float64)
        if np.any(priorities < 0) or not np.all(np.isfinite(priorities)):
            raise ValueError("priorities must be finite and non-negative")
        nodes = np.asarray(indices) + self._leaves
        self._tree[nodes] = priorities
        nodes = np.unique(nodes // 2)
        while nodes[0] >= 1:
            self._tree[nodes] = self._tree[2 * nodes] + self._tree[2 * nodes + 1]
            if nodes[0] == 1:
                break
            nodes = np.unique(nodes // 2)

    def set_all(self, priorities: np.ndarray) -> None:
        """Replaces every priority and rebuilds the tree in O(N)."""
        priorities = np.asarray(priorities, dtype=np.float64)
        if priorities.shape != (self.size,):
            raise ValueError(f"expected {self.size} priorities, got {priorities.shape}")
        if np.any(priorities < 0) or not np.all(np.isfinite(priorities)):
            raise ValueError("priorities must be finite and non-negative")
        self._tree[:] = 0.0
        self._tree[self._leaves : self._leaves + self.size] = priorities
        for level_start in (1 << k for k in range(int(np.log2(self._leaves)) - 1, -1, -1)):
            nodes = np.arange(level_start, 2 * level_start)
            self._tree[nodes] = self._tree[2 * nodes] + self._tree[2 * nodes + 1]

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Draws ``count`` item indices, each with probability priority / total."""
        if self.total <= 0:
            raise ValueError("cannot sample: all priorities are zero")
        targets = rng.uniform(0.0, self.total, count)
        nodes = np.ones(count, dtype=np.int64)
        while nodes[0] < self._leaves:
            left = 2 * nodes
            go_right = targets >= self._tree[left]
            targets = np.where(go_right, targets - self._tree[left], targets)
            nodes = np.where(go_right, left + 1, left)
        # Floating-point round-off can land on a zero-priority padding leaf; map it back into range.
        return np.minimum(nodes - self._leaves, self.size - 1)


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size (sum w)^2 / sum w^2, as a fraction of the number of weights."""
    weights = np.asarray(weights, dtype=np.float64)
    total_sq = float(np.sum(weights**2))
    return float(np.sum(weights) ** 2 / (len(weights) * total_sq)) if total_sq > 0 else 0.0
