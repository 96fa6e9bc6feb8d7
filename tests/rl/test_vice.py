"""VICE: the online success classifier, its relabelling of the replay buffer, and a VICE run resumed exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from cfpred.rl.train import PolicyTrainConfig, train_policy
from cfpred.rl.vice import VICE_MAX_LOGIT, OnlineVice, SuccessClassifier
from tests.configs import small_run
from tests.rl.interrupt import interrupt_training_at


@pytest.fixture(scope="module")
def success_dataset_dir(tmp_path_factory) -> Path:
    """PBVS runs long enough to succeed: VICE's examples of success."""
    from cfpred.data import CollectionConfig, collect

    out = tmp_path_factory.mktemp("data") / "pbvs"
    collect(out, CollectionConfig(runs=3, pbvs_fraction=1.0, seed=0), progress=False)
    return out


def test_the_classifier_learns_to_tell_success_states_and_restores_exactly() -> None:
    rng = np.random.default_rng(0)
    positives = rng.normal(1.0, 0.3, (200, 5)).astype(np.float32)
    negatives = rng.normal(-1.0, 0.3, (500, 5)).astype(np.float32)
    classifier = SuccessClassifier(5, seed=0)
    classifier.fit(positives, negatives, steps=200)
    assert (
        classifier.log_success(positives).mean() > np.log(0.9) > np.log(0.1) > classifier.log_success(negatives).mean()
    )
    values = classifier.log_success(np.concatenate([positives, negatives]) * 100)
    assert values.max() <= 0 and values.min() >= -VICE_MAX_LOGIT - 1e-4
    assert classifier.log_success(positives[0]).shape == ()
    twin = SuccessClassifier(5, seed=0)
    twin.restore(classifier.state())
    classifier.fit(positives, negatives, steps=5)
    twin.fit(positives, negatives, steps=5)
    assert np.array_equal(classifier.log_success(negatives), twin.log_success(negatives))


def test_an_update_relabels_every_reward_but_success() -> None:
    buffer = ReplayBuffer(100, spaces.Box(-5, 5, (3,)), spaces.Box(-1, 1, (2,)), handle_timeout_termination=True)
    rng = np.random.default_rng(1)
    for index in range(30):
        success, timeout = index % 10 == 9, index % 10 == 4
        buffer.add(
            rng.normal(size=(1, 3)),
            rng.normal(size=(1, 3)),
            rng.uniform(-1, 1, (1, 2)),
            np.array([10.0 if success else -0.5]),
            np.array([success or timeout]),
            [{"TimeLimit.truncated": timeout}],
        )
    vice = OnlineVice(SuccessClassifier(3, seed=0), success_reward=10.0, learning_starts=0, interval=50)
    with pytest.raises(RuntimeError, match="success examples"):
        vice.after_step(50, buffer)
    with pytest.raises(ValueError, match="no successful run"):
        vice.set_success_examples(np.zeros((0, 3)))
    vice.set_success_examples(rng.normal(2.0, 0.1, (20, 3)).astype(np.float32))
    assert vice.after_step(49, buffer) is None
    assert vice.after_step(50, buffer) is not None
    rewards = buffer.rewards[:30, 0]
    success = np.arange(30) % 10 == 9
    assert np.all(rewards[success] == 10.0)
    np.testing.assert_allclose(
        rewards[~success], vice.classifier.log_success(buffer.next_observations[:30, 0])[~success]
    )


def _config(gvf: Path, prior: Path, **overrides) -> PolicyTrainConfig:
    values = {
        "gvf": str(gvf),
        "reward": "vice",
        "prior_data": str(prior),
        "steps": 400,
        "eval_interval": 400,
        "checkpoint_interval": 200,
        "buffer_size": 2000,
        "vice_interval": 100,
    }
    return small_run(**{**values, **overrides})


def test_a_vice_run_learns_its_reward_and_resumes_to_the_uninterrupted_run(
    tiny_gvf_dir: Path, success_dataset_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    config = _config(tiny_gvf_dir, success_dataset_dir)
    uninterrupted = train_policy(config, tmp_path / "whole", progress=False)
    assert (tmp_path / "whole" / "checkpoint" / "vice.pt").is_file()
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 300)
        with pytest.raises(KeyboardInterrupt):
            train_policy(config, tmp_path / "run", progress=False)
    resumed = train_policy(config, tmp_path / "run", resume=True, progress=False)
    assert resumed.pop("wall_seconds") > 0 and uninterrupted.pop("wall_seconds") > 0
    assert resumed == uninterrupted
    assert (tmp_path / "run" / "episodes.csv").read_text() == (tmp_path / "whole" / "episodes.csv").read_text()
    assert (tmp_path / "run" / "policy.msgpack").read_bytes() == (tmp_path / "whole" / "policy.msgpack").read_bytes()


def test_vice_needs_prior_data_and_the_synchronous_learner(tiny_gvf_dir: Path, success_dataset_dir: Path) -> None:
    with pytest.raises(ValueError, match="give --prior-data"):
        _config(tiny_gvf_dir, success_dataset_dir, prior_data=None)
    with pytest.raises(ValueError, match="drop --parallel"):
        _config(tiny_gvf_dir, success_dataset_dir, parallel=True)
