"""A collection in several processes (cfpred.data.ahead) gives the dataset one process gives, array for array."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from cfpred.data import CollectionConfig, OfflineDataset, collect, load_dataset
from cfpred.data.ahead import EpisodesAhead, expected_plan
from cfpred.data.dataset import DIGESTS_KEY
from cfpred.data.plan import PlannedEpisode, full_budgets
from cfpred.data.shards import shard_path
from tests.data.interrupt import interrupt_collection_at

# A budget whose last episodes are cut (so the real plan leaves the index-only one), with handovers.
BUDGET = CollectionConfig(
    transitions_per_controller=150, seed=6, max_steps=25, image_size=32, handover_fraction=0.3, handover_steps=(4, 9)
)


def assert_same_dataset(found: OfflineDataset, wanted: OfflineDataset) -> None:
    assert found.metadata[DIGESTS_KEY] == wanted.metadata[DIGESTS_KEY]
    assert np.array_equal(found.observations["image"], wanted.observations["image"])
    assert np.array_equal(found.actions, wanted.actions)
    assert list(found.episode_controllers) == list(wanted.episode_controllers)
    assert np.array_equal(found.episode_handover_steps, wanted.episode_handover_steps)


@pytest.mark.parametrize(
    "config", [BUDGET, CollectionConfig(runs=7, seed=3, max_steps=20, image_size=32)], ids=["budget", "runs"]
)
def test_helpers_give_the_dataset_one_process_gives(tmp_path: Path, config: CollectionConfig) -> None:
    alone = load_dataset(collect(tmp_path / "one", config, progress=False))
    for workers in (2, 3):
        helped = collect(tmp_path / f"w{workers}", config, progress=False, workers=workers)
        assert_same_dataset(load_dataset(helped), alone)
    if config.by_transitions:  # some episode was cut at a budget's end: a plan no helper could assume
        lengths = np.bincount(alone.episode_index)
        succeeded = np.bincount(alone.episode_index, weights=alone.terminated) > 0
        cut = [i for i in range(alone.num_episodes) if lengths[i] < config.max_steps and not succeeded[i]]
        assert cut


def test_an_interrupted_collection_with_helpers_resumes_to_the_same_dataset(tmp_path: Path, monkeypatch) -> None:
    alone = load_dataset(collect(tmp_path / "one", BUDGET, progress=False))
    out = tmp_path / "resumed"
    with monkeypatch.context() as patch:
        interrupt_collection_at(patch, 3)  # the collecting process's third episode of its own
        with pytest.raises(KeyboardInterrupt):
            collect(out, BUDGET, progress=False, workers=2)
    assert_same_dataset(load_dataset(collect(out, BUDGET, progress=False, workers=2)), alone)
    assert not out.with_name(out.name + ".partial").exists()


def test_the_collecting_process_takes_over_from_a_stopped_helper(tmp_path: Path) -> None:
    partial = tmp_path / "out.partial"
    (partial / "shards").mkdir(parents=True)
    ahead = EpisodesAhead(BUDGET, partial, workers=2)
    ahead.stop()
    left = full_budgets(BUDGET)
    for index in (1, 2):  # the helper's, which would be waited for forever; the collecting process's own
        planned = expected_plan(BUDGET, index, left, fixed=[])
        assert planned is not None
        ahead.publish(index, left)
        assert take_within(ahead, planned, shard_path(partial / "shards", index), seconds=60) is False


def take_within(ahead: EpisodesAhead, planned: PlannedEpisode, shard: Path, seconds: float) -> bool | None:
    """``ahead.take``'s answer, or None where it is still waiting after ``seconds`` (in a thread, so that a take
    that waits forever fails the test instead of hanging it)."""
    answers: list[bool] = []
    waiting = threading.Thread(target=lambda: answers.append(ahead.take(planned, shard)), daemon=True)
    waiting.start()
    waiting.join(timeout=seconds)
    return answers[0] if answers else None


def test_workers_below_one_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        collect(tmp_path / "out", BUDGET, progress=False, workers=0)
