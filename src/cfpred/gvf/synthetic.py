"""A small off-policy prediction problem whose answer is known exactly: for testing GVF learners.

State x = (s, a_prev) with s in R^d; actions a in [-1, 1]^d; dynamics s' = alpha * s + beta * a
(deterministic); cumulant c = s'. Under the demon tau = N(a_prev, std^2 I) the expected action stays a_prev
at every future step, so E[s_{t+k+1}] = alpha E[s_{t+k}] + beta a_prev and the GVF value
v(x) = sum_k gamma^k E[s_{t+k+1}] has a closed form. The behaviour policy mu = TruncN(a_prev + shift,
behaviour_std^2 I) on the box drifts away from "keep doing what you did", so an uncorrected learner
predicts the wrong (drifting) future.

Transitions are independent draws of (s, a_prev), each stored as a one-step episode truncated by time
(the learner bootstraps from its next state), with the true behaviour log-density kept for comparison.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from cfpred.controllers.distributions import BoxActionDistribution
from cfpred.data.dataset import OfflineDataset


@dataclasses.dataclass(frozen=True)
class LinearGaussianProblem:
    """Parameters of the problem (see the module docstring).

    Attributes:
        dim: Dimension of s and of the action.
        alpha: State decay per step.
        beta: Action gain per step.
        shift: Mean drift of the behaviour policy relative to the previous action.
        behaviour_std: Standard deviation of the behaviour policy.
        demon_std: Standard deviation of the demon.
        prev_action_range: Half-width of the box the previous actions of the data are drawn from.
    """

    dim: int = 2
    alpha: float = 0.8
    beta: float = 0.5
    shift: float = 0.1
    behaviour_std: float = 0.15
    demon_std: float = 0.05
    prev_action_range: float = 0.7

    def behaviour(self, prev_action: np.ndarray) -> BoxActionDistribution:
        """mu(. | a_prev)."""
        return BoxActionDistribution(np.clip(prev_action + self.shift, -1, 1), self.behaviour_std)

    def true_values(self, states: np.ndarray, prev_actions: np.ndarray, gamma: float, terms: int = 2000) -> np.ndarray:
        """Exact demon values v(s, a_prev) at discount gamma, (B, dim) (the sum truncated where gamma^k < 1e-300)."""
        mean = np.array(states, dtype=np.float64)
        value = np.zeros_like(mean)
        discount = 1.0
        for _ in range(terms):
            mean = self.alpha * mean + self.beta * prev_actions
            value += discount * mean
            discount *= gamma
            if discount < 1e-300:
                break
        return value

    def dataset(self, transitions: int, seed: int) -> OfflineDataset:
        """Draws the offline data."""
        rng = np.random.default_rng(seed)
        states = rng.uniform(-1, 1, (transitions, self.dim))
        prev_actions = rng.uniform(-self.prev_action_range, self.prev_action_range, (transitions, self.dim))
        actions = np.empty_like(prev_actions)
        log_probs = np.empty(transitions)
        for i in range(transitions):
            distribution = self.behaviour(prev_actions[i])
            actions[i] = distribution.sample(rng)
            log_probs[i] = distribution.log_prob(actions[i])
        next_states = self.alpha * states + self.beta * actions
        # Observation rows: 2i is the start state, 2i + 1 the next state, of transition i.
        joints = np.stack([states, next_states], axis=1).reshape(-1, self.dim).astype(np.float32)
        prev = np.stack([prev_actions, actions], axis=1).reshape(-1, self.dim).astype(np.float32)
        cumulant = np.stack([states, next_states], axis=1).reshape(-1, self.dim)
        behaviour_log_prob = np.stack([np.full(transitions, np.nan), log_probs], axis=1).reshape(-1)
        return OfflineDataset(
            observations={"joints": joints, "prev_action": prev, "torques": np.zeros_like(joints)},
            infos={"cumulant": cumulant, "behaviour_log_prob": behaviour_log_prob},
            actions=actions.astype(np.float32),
            rewards=np.zeros(transitions),
            terminated=np.zeros(transitions, dtype=bool),
            truncated=np.ones(transitions, dtype=bool),
            obs_index=np.arange(transitions) * 2,
            episode_index=np.arange(transitions),
            episode_seeds=np.arange(transitions),
            episode_controllers=np.array(["behaviour"] * transitions),
            episode_handover_steps=np.full(transitions, -1),
            metadata={"synthetic": json.dumps(dataclasses.asdict(self))},
        )
