"""Offline transitions as the online agent sees them, to prefill its replay buffer.

RLPD (Ball et al. 2023) and SERL put prior data into the online agent's replay buffer; here the prior data
are the very runs the GVF learned from. Each transition is mapped through the online env's own state and
reward providers, in batches: psi of every observation from one batched GVF pass (when the state or the
reward reads it), the info entries the dataset does not store (the oracle reward's insertion depth, say)
from its saved simulator states, the action divided by the policy's action scale. A transition whose action
the policy cannot express (a joint velocity beyond ``action_scale``, as PBVS's fast approach moves are) is
left out, so every stored action is one the policy could have taken. A dataset episode cut by its step
limit ends in a failure, as an online one cut by the time limit does (the terminal reward's -success_reward).
With ``stop_penalty``, a transition into an observation where the safety monitor or a reflex stopped the arm
(a robot dataset's ``safety_stop`` and ``robot_fault`` infos) is a terminal failure, as online
(:class:`~cfpred.rl.wrappers.StopPenaltyWrapper`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cfpred.data.dataset import DIGESTS_KEY, ROBOT_STOP_KEYS, recorded_digests
from cfpred.rl.learners import Transition
from cfpred.rl.rewards import stops_as_failures

if TYPE_CHECKING:
    import gymnasium as gym

    from cfpred.data import OfflineDataset
    from cfpred.rl.config import PolicyTrainConfig


def observation_infos(
    dataset: OfflineDataset, keys: set[str], env: gym.Env, config: PolicyTrainConfig
) -> dict[str, np.ndarray]:
    """The info entries ``keys`` of every observation of ``dataset``, as ``env``'s steps would give them.

    ``psi`` comes from ``env``'s GVF, entries the dataset stores from the dataset, the rest from the env's
    info at each saved simulator state (``PegInHoleEnv.set_state``, in an env of ``config.env_kwargs`` that
    renders no image).
    """
    from cfpred.envs.peg_in_hole import PegInHoleEnv

    infos = {key: dataset.infos[key] for key in keys if key in dataset.infos}
    if "psi" in keys:
        infos["psi"] = env.get_wrapper_attr("model").predict(dataset.observations).astype(np.float32)
    replayed = sorted(keys - set(infos))
    if replayed:
        simulator = PegInHoleEnv(**{**config.env_kwargs, "observe_image": False})
        rows = [simulator.set_state(state)[1] for state in dataset.sim_states(f"prior data for {sorted(replayed)}")]
        simulator.close()
        infos.update({key: np.array([row[key] for row in rows]) for key in replayed})
    return infos


def prior_transitions(
    dataset_dir: Path, env: gym.Env, config: PolicyTrainConfig, loaded: OfflineDataset | None = None
) -> list[Transition]:
    """The dataset's expressible transitions, in its order, as (state, next state, action, reward, terminated,
    truncated) for an agent on ``env`` (a :func:`cfpred.rl.wrappers.make_online_env` of ``config``).

    Args:
        dataset_dir: The dataset's directory.
        env: The online env.
        config: The online run's configuration.
        loaded: The dataset of ``dataset_dir`` when the caller has it loaded already (the pipeline's, which
            loaded it to train the GVF): not read again, which takes about 10 s for the paper profile's.

    Raises:
        DatasetError: the dataset is missing or invalid.
        ValueError: ``loaded`` is not the dataset of ``dataset_dir`` (its episodes' digests differ).
    """
    from cfpred.data import load_dataset

    dataset = load_dataset(dataset_dir) if loaded is None else _check_loaded_from(loaded, dataset_dir)
    state, reward = env.get_wrapper_attr("state_provider"), env.get_wrapper_attr("reward_provider")
    infos = observation_infos(dataset, (set(state.info_keys) | set(reward.info_keys)) - {"policy_state"}, env, config)
    states = env.get_wrapper_attr("policy_state")(dataset.observations, infos)
    if "policy_state" in reward.info_keys:
        infos["policy_state"] = states
    next_rows = dataset.next_obs_index
    rewards = reward.rewards({key: value[next_rows] for key, value in infos.items()}, dataset.truncated)
    terminated, truncated = dataset.terminated, dataset.truncated
    if config.stop_penalty is not None:
        stopped = _stopped_arm(dataset)[next_rows]
        rewards, terminated, truncated = stops_as_failures(rewards, terminated, truncated, stopped, config.stop_penalty)
    actions = (dataset.actions / config.action_scale).astype(np.float32)
    expressible = np.abs(actions).max(axis=1) <= 1.0
    return [
        Transition(
            states[dataset.obs_index[i]],
            states[next_rows[i]],
            actions[i],
            float(rewards[i]),
            bool(terminated[i]),
            bool(truncated[i]),
        )
        for i in np.flatnonzero(expressible)
    ]


def _check_loaded_from(dataset: OfflineDataset, dataset_dir: Path) -> OfflineDataset:
    """``dataset``, once its episodes' digests are found to be the ones recorded in ``dataset_dir``."""
    if recorded_digests(dataset_dir) != dataset.metadata.get(DIGESTS_KEY):
        raise ValueError(f"the loaded prior data is not the dataset in {dataset_dir}: their episodes differ")
    return dataset


def _stopped_arm(dataset: OfflineDataset) -> np.ndarray:
    """Per observation, whether the safety monitor or a reflex stopped the arm there: a robot dataset's
    infos; all False for the simulator's, which has no safety monitor."""
    stopped = np.zeros(len(dataset.observations["joints"]), bool)
    for key in ROBOT_STOP_KEYS:
        if key in dataset.infos:
            stopped = stopped | np.asarray(dataset.infos[key], bool)
    return stopped
