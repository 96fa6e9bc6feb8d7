"""The online learners: SBX's SAC, CrossQ and TQC (JAX), built from a :class:`PolicyTrainConfig`-like spec,
and their state saved and restored exactly.

SBX (the JAX Stable-Baselines, kept by SB3's authors) has SB3's API with updates several times cheaper on
a CPU (``benchmarks/online_speed.py``). cfpred drives the agent itself (``cfpred.rl.train``): it acts with
``agent.policy.predict``, adds transitions to ``agent.replay_buffer`` and calls ``agent.train``; SB3's
``learn`` loop, its callbacks and its own checkpoint format are not used.
"""

from __future__ import annotations

import functools
import pickle
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cfpred.rl.config import ALGORITHMS, AlgorithmName

if TYPE_CHECKING:
    import gymnasium as gym
    from sbx import SAC, TQC, CrossQ
    from stable_baselines3.common.buffers import ReplayBuffer

    Agent = SAC | CrossQ | TQC
    """An SBX agent of one of :data:`ALGORITHMS` (a name for annotations; SBX is imported on first use)."""


def algorithm_class(name: AlgorithmName) -> type[Agent]:
    """SBX's class for ``name``.

    Raises:
        ValueError: ``name`` is not one of :data:`ALGORITHMS`.
    """
    import sbx

    classes: dict[str, type[Agent]] = {"sac": sbx.SAC, "crossq": sbx.CrossQ, "tqc": sbx.TQC}
    if name not in classes:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")
    return classes[name]


def vector_size(space: gym.Space) -> int:
    """The length of the vectors of a 1-D space (a policy's states and actions are flat).

    Raises:
        ValueError: the space is not 1-D.
    """
    if space.shape is None or len(space.shape) != 1:
        raise ValueError(f"the online learner needs flat (1-D) observations and actions, got {space}")
    return int(space.shape[0])


def build_agent(name: AlgorithmName, env: gym.Env, kwargs: dict[str, Any]) -> Agent:
    """A fresh SBX agent of algorithm ``name`` on ``env`` with ``kwargs`` (see ``PolicyTrainConfig.agent_kwargs``).

    A ``pixel_side`` in ``kwargs["policy_kwargs"]`` (the end-to-end state's, with its ``pixel_shift``) makes it
    a pixel learner (:func:`cfpred.rl.pixels.pixel_agent_class`) whose networks encode the observation's
    leading pixels.

    Raises:
        ValueError: pixels with an algorithm that has no pixel learner.
    """
    policy_kwargs = dict(kwargs.get("policy_kwargs", {}))
    side = policy_kwargs.pop("pixel_side", None)
    shift = policy_kwargs.pop("pixel_shift", 0)
    if side is None:
        return algorithm_class(name)("MlpPolicy", env, **kwargs)
    from cfpred.rl.pixels import pixel_agent_class, pixel_policy_kwargs

    algorithm = pixel_agent_class(name, side, shift)
    policy_kwargs.update(pixel_policy_kwargs(algorithm, side))
    return algorithm("MlpPolicy", env, **{**kwargs, "policy_kwargs": policy_kwargs})


_NETWORK_STATES = ("actor_state", "qf_state", "qf1_state", "qf2_state")
"""The policy attributes that hold train states: TQC has two quantile critics, SAC and CrossQ one ensemble."""


def _sample_and_advance(sample_action: Any, actor_state: Any, observation: Any, key: Any) -> tuple[Any, Any]:
    """One policy sample for one observation, and the next key: a single compiled call per env step."""
    import jax

    key, noise_key = jax.random.split(key)
    return sample_action(actor_state, observation[None], noise_key)[0], key


@functools.cache
def _compiled_sample() -> Any:
    """:func:`_sample_and_advance`, compiled once per process (the policy's ``sample_action`` is static)."""
    import jax

    return jax.jit(_sample_and_advance, static_argnums=0)


def explore(agent: Agent, observation: np.ndarray) -> np.ndarray:
    """A sample of the agent's policy for one observation, advancing the policy's noise key.

    The same draw as SBX's ``policy.predict(deterministic=False)`` makes, in one compiled call instead of
    three dispatches (key split, sample, clip): about 0.6 ms less per env step on one core.
    """
    policy = agent.policy
    action, policy.noise_key = _compiled_sample()(
        type(policy).sample_action, policy.actor_state, observation, policy.noise_key
    )
    return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)


def _learner_state(agent: Agent) -> dict[str, Any]:
    """Everything of the agent that training changes: networks, optimisers, temperature and JAX keys."""
    networks = {name: getattr(agent.policy, name) for name in _NETWORK_STATES if hasattr(agent.policy, name)}
    return {
        "networks": networks,
        "ent_coef": agent.ent_coef_state,
        "key": agent.key,
        "policy_key": agent.policy.key,
        "noise_key": agent.policy.noise_key,
        "n_updates": np.int64(agent._n_updates),
    }


def _canonical_bytes(tree: Any) -> bytes:
    """``tree`` as flax bytes with every mapping's keys in sorted order.

    Flax writes a dict in its insertion order, which is not a function of the values: a freshly built or
    restored network lists a layer's ``kernel`` before its ``bias``, one that optax has updated the other
    way round (JAX rebuilds dicts in sorted key order). Sorting makes equal states equal bytes, so that a
    resumed run's policy file is the uninterrupted run's, byte for byte.
    """
    import flax.serialization
    import jax

    return flax.serialization.to_bytes(jax.tree_util.tree_map(np.asarray, flax.serialization.to_state_dict(tree)))


def save_learner(agent: Agent, path: Path) -> None:
    """Writes the learner state (:func:`_learner_state`) to ``path`` as flax bytes."""
    Path(path).write_bytes(_canonical_bytes(_learner_state(agent)))


def load_learner(agent: Agent, path: Path) -> None:
    """Restores a state written by :func:`save_learner` into ``agent``, built with the same configuration.

    Raises:
        ValueError: the file does not hold the state of an agent of this configuration.
    """
    import flax.serialization

    try:
        state = flax.serialization.from_bytes(_learner_state(agent), Path(path).read_bytes())
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{path} is not a learner state of this configuration: {error}") from error
    for name, network in state["networks"].items():
        setattr(agent.policy, name, network)
    agent.ent_coef_state, agent.key = state["ent_coef"], state["key"]
    agent.policy.key, agent.policy.noise_key = state["policy_key"], state["noise_key"]
    agent._n_updates = int(state["n_updates"])


def _actor_variables(agent: Agent) -> dict[str, Any]:
    """What acting reads: the actor's parameters (and CrossQ's batch statistics), no optimiser state."""
    state = agent.policy.actor_state
    variables = {"params": state.params}
    if hasattr(state, "batch_stats"):
        variables["batch_stats"] = state.batch_stats
    return variables


def actor_bytes(agent: Agent) -> bytes:
    """The acting part of the agent (the actor's variables and the exploration key) as flax bytes, keys sorted."""
    return _canonical_bytes({"actor": _actor_variables(agent), "noise_key": agent.policy.noise_key})


def set_actor(agent: Agent, data: bytes, noise_key: bool = False) -> None:
    """Loads an actor written by :func:`actor_bytes` into ``agent``; its exploration key too if ``noise_key``.

    Raises:
        ValueError: the bytes are not an actor of this configuration.
    """
    import flax.serialization

    target = {"actor": _actor_variables(agent), "noise_key": agent.policy.noise_key}
    try:
        state = flax.serialization.from_bytes(target, data)
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"not an actor of this configuration: {error}") from error
    agent.policy.actor_state = agent.policy.actor_state.replace(**state["actor"])
    if noise_key:
        agent.policy.noise_key = state["noise_key"]


def replay_buffer(agent: Agent) -> ReplayBuffer:
    """The agent's replay buffer.

    Raises:
        RuntimeError: the agent has none (SB3 makes it in ``_setup_model``, which :func:`build_agent` runs).
    """
    if agent.replay_buffer is None:
        raise RuntimeError(f"the {type(agent).__name__} agent has no replay buffer; build it with build_agent")
    return agent.replay_buffer


def _buffer_state(buffer: Any) -> dict[str, Any]:
    """What a replay buffer holds: its arrays (by attribute name), position and fill flag, and the shapes
    that a restoring agent must share. Not the buffer object, whose pickle carries its spaces and their
    generators, so that equal buffers give equal bytes: with SB3's own ``save_replay_buffer`` two identical
    runs write different checkpoint bytes (``tests/test_integrity.py``,
    ``test_identical_runs_write_identical_checkpoints_and_resolved_paths``, fails with it; tried 2026-12-22)."""
    arrays = {name: value for name, value in sorted(vars(buffer).items()) if isinstance(value, np.ndarray)}
    return {
        "obs_shape": tuple(buffer.obs_shape),
        "action_dim": int(buffer.action_dim),
        "pos": int(buffer.pos),
        "full": bool(buffer.full),
        "arrays": arrays,
    }


def save_replay_buffer(agent: Agent, path: Path) -> None:
    """Pickles the replay buffer's arrays, position and fill flag (:func:`_buffer_state`)."""
    with open(path, "wb") as file:
        pickle.dump(_buffer_state(replay_buffer(agent)), file, protocol=pickle.HIGHEST_PROTOCOL)


def load_replay_buffer(agent: Agent, path: Path) -> None:
    """Restores a replay buffer written by :func:`save_replay_buffer` into the agent's own.

    Raises:
        ValueError: the buffer's observation or action shape, or its arrays, are not the agent's.
    """
    with open(path, "rb") as file:
        state = pickle.load(file)
    current = replay_buffer(agent)
    if state["obs_shape"] != tuple(current.obs_shape) or state["action_dim"] != current.action_dim:
        raise ValueError(
            f"{path} holds a replay buffer of observations {state['obs_shape']} and {state['action_dim']}-D "
            f"actions; the agent has {current.obs_shape} and {current.action_dim}"
        )
    expected = _buffer_state(current)["arrays"]
    found = state["arrays"]
    if set(found) != set(expected) or any(found[k].shape != expected[k].shape for k in expected):
        raise ValueError(f"{path} holds a replay buffer of another size or layout than the agent's")
    for name, array in found.items():
        setattr(current, name, array)
    current.pos, current.full = state["pos"], state["full"]
