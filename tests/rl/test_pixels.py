"""The end-to-end baseline: the pooled image as the state, CrossQ with unrolled steps equal to SBX's, and a
tiny run on the real env that trains the CNN encoders and loads back."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from cfpred.bench.online_speed import ToyEnv
from cfpred.rl.agents import build_agent
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.states import END_TO_END_SIDE, EndToEndState
from cfpred.rl.train import load_finished_run, train_policy


def test_the_end_to_end_state_is_the_image_averaged_over_blocks_in_zero_to_one() -> None:
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (2, 84, 84, 3), dtype=np.uint8)
    state = EndToEndState()
    features = state.features({"image": images}, {})
    assert features.shape == (2, state.size) == (2, END_TO_END_SIDE * END_TO_END_SIDE * 3)
    assert features.dtype == np.float32 and 0 <= features.min() and features.max() <= 1
    block = images[1, 3:6, 6:9].reshape(9, 3).mean(axis=0) / 255  # pooled pixel (1, 2)
    np.testing.assert_allclose(features[1].reshape(END_TO_END_SIDE, END_TO_END_SIDE, 3)[1, 2], block, rtol=1e-6)
    np.testing.assert_array_equal(state.features({"image": images[0]}, {}), features[0])  # one step
    with pytest.raises(ValueError, match="their side must be a multiple of 28, got 64"):
        state.features({"image": images[:, :64, :64]}, {})
    with pytest.raises(ValueError, match="from pixels with sac or crossq only"):
        PolicyTrainConfig(state="end_to_end", reward="oracle", algo="tqc")
    with pytest.raises(ValueError, match=r"pixel_shift must be in \[0, 28\)"):
        PolicyTrainConfig(state="end_to_end", reward="oracle", algo="sac", pixel_shift=28)


def _trained_parameters(agent, size: int) -> list[np.ndarray]:
    from stable_baselines3.common.logger import configure

    agent.set_logger(configure(None, []))
    rng = np.random.default_rng(1)
    for _ in range(64):
        observation = rng.random((1, size), dtype=np.float32)
        agent.replay_buffer.add(observation, observation, rng.uniform(-1, 1, (1, 7)), rng.random(1), np.zeros(1), [{}])
    agent.train(gradient_steps=5, batch_size=16)
    return [np.asarray(leaf) for leaf in jax.tree_util.tree_leaves((agent.policy.qf_state, agent.policy.actor_state))]


@pytest.mark.parametrize("algo", ["crossq", "sac"])
def test_the_pixel_learners_unroll_sbx_to_the_same_updates(algo: str) -> None:
    """Without pixels (no shift) the unrolled loop must compute what SBX's fori_loop does (floats to rounding)."""
    from sbx import SAC, CrossQ

    from cfpred.rl.pixels import PixelCrossQ, PixelSAC

    kwargs = {"buffer_size": 100, "learning_starts": 0, "seed": 3, "policy_kwargs": {"net_arch": [16, 16]}}
    sbx_class, unrolled_class = (CrossQ, PixelCrossQ) if algo == "crossq" else (SAC, PixelSAC)
    sbx = _trained_parameters(sbx_class("MlpPolicy", ToyEnv(10), **kwargs), 10)
    unrolled = _trained_parameters(unrolled_class("MlpPolicy", ToyEnv(10), **kwargs), 10)
    assert len(sbx) == len(unrolled)
    for a, b in zip(sbx, unrolled):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)


def test_a_shift_moves_each_image_by_its_own_offset_and_leaves_the_rest() -> None:
    from cfpred.rl.pixels import shift_pixels

    side, pad = 6, 2
    rng = np.random.default_rng(0)
    observations = rng.random((5, side * side * 3 + 4), dtype=np.float32)
    shifted = np.asarray(shift_pixels(observations, jax.random.PRNGKey(0), side, pad))
    np.testing.assert_array_equal(shifted[:, side * side * 3 :], observations[:, side * side * 3 :])
    images = observations[:, : side * side * 3].reshape(5, side, side, 3)
    padded = np.pad(images, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    offsets = []
    for image, result in zip(padded, shifted[:, : side * side * 3].reshape(5, side, side, 3)):
        found = [
            (row, column)
            for row in range(2 * pad + 1)
            for column in range(2 * pad + 1)
            if np.array_equal(image[row : row + side, column : column + side], result)
        ]
        assert found, "every shifted image is a crop of its padded image"
        offsets.append(found[0])
    assert len(set(offsets)) > 1  # each image its own offset
    again = np.asarray(shift_pixels(observations, jax.random.PRNGKey(0), side, pad))
    np.testing.assert_array_equal(shifted, again)  # the key decides it


def test_pixel_agents_encode_the_leading_pixels_and_refuse_other_algorithms() -> None:
    size = END_TO_END_SIDE * END_TO_END_SIDE * 3 + 7
    config = PolicyTrainConfig(state="end_to_end", reward="oracle", algo="crossq", buffer_size=100, learning_starts=0)
    agent = build_agent("crossq", ToyEnv(size), config.agent_kwargs())
    assert type(agent).__name__ == "PixelCrossQ"
    assert "PixelEncoder_0" in agent.policy.actor_state.params and "PixelEncoder_0" in agent.policy.qf_state.params
    before = _trained_parameters(agent, size)
    assert len(before) > 0 and all(np.isfinite(leaf).all() for leaf in before)
    assert type(build_agent("sac", ToyEnv(size), config.agent_kwargs())).pixel_shift == config.pixel_shift == 2
    with pytest.raises(ValueError, match="crossq or sac"):
        build_agent("tqc", ToyEnv(size), config.agent_kwargs())


def test_a_tiny_end_to_end_run_trains_its_encoders_and_loads_back(tmp_path: Path) -> None:
    config = PolicyTrainConfig(
        state="end_to_end",
        reward="oracle",
        algo="sac",
        steps=150,
        learning_starts=50,
        batch_size=16,
        buffer_size=300,
        eval_interval=150,
        eval_episodes=1,
        checkpoint_interval=150,
    )
    summary = train_policy(config, tmp_path / "run", progress=False)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert summary["steps"] == 150 and saved["observation_size"] == END_TO_END_SIDE * END_TO_END_SIDE * 3 + 7
    _, env, agent = load_finished_run(tmp_path / "run")
    observation, _ = env.reset(seed=0)
    action, _ = agent.predict(observation, deterministic=True)
    assert action.shape == (7,) and np.isfinite(action).all()
    env.close()


def test_prior_data_enters_the_replay_buffer_as_pooled_pixels(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    from cfpred.data import load_dataset
    from cfpred.rl.train import PolicyTrainer

    config = PolicyTrainConfig(
        state="end_to_end", reward="oracle", algo="crossq", prior_data=str(tiny_dataset_dir), buffer_size=2000
    )
    trainer = PolicyTrainer(config, tmp_path / "run")
    trainer._prefill()
    buffer, dataset = trainer.agent.replay_buffer, load_dataset(tiny_dataset_dir)
    assert buffer.size() > 0 and buffer.observations.shape[-1] == END_TO_END_SIDE * END_TO_END_SIDE * 3 + 7
    first_image = EndToEndState().features({"image": dataset.observations["image"][0]}, {})
    np.testing.assert_array_equal(buffer.observations[0, 0, : first_image.size], first_image)
    trainer.close()
