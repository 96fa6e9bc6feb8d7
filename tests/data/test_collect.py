"""Collection writes a complete, validated Minari dataset; interruptions resume; bad files are named."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import minari
import numpy as np
import pytest

from cfpred.data import CollectionConfig, DatasetError, collect, load_dataset
from cfpred.data.dataset import DIGESTS_KEY, OfflineDataset, episode_digest, recorded_digests
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.sim.scene import SceneConfig
from tests.data.interrupt import interrupt_collection_at
from tests.manifests import reseal


def test_dataset_holds_every_documented_field(tiny_dataset_dir: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    assert dataset.num_episodes == 4
    assert sorted(dataset.episode_controllers) == ["pbvs", "pbvs", "random", "random"]
    np.testing.assert_array_equal(dataset.episode_seeds, [0, 1, 2, 3])
    observations = dataset.num_transitions + dataset.num_episodes
    assert dataset.observations["image"].shape == (observations, 84, 84, 3)
    assert dataset.observations["image"].dtype == np.uint8
    for key in ("joints", "torques", "prev_action"):
        assert dataset.observations[key].shape == (observations, 7)
    assert dataset.infos["relative_pose"].shape == (observations, 6)
    assert dataset.infos["sim_state"].shape[0] == observations
    assert dataset.actions.shape == (dataset.num_transitions, 7)
    # The reset's log-density is undefined (no action led there); every step's is finite.
    first_rows = dataset.obs_index[np.r_[0, np.flatnonzero(np.diff(dataset.episode_index)) + 1]]
    assert np.all(np.isnan(dataset.infos["behaviour_log_prob"][first_rows]))
    assert np.all(np.isfinite(dataset.infos["behaviour_log_prob"][dataset.next_obs_index]))
    # prev_action of the next state is the action taken.
    np.testing.assert_array_equal(dataset.observations["prev_action"][dataset.next_obs_index], dataset.actions)
    # Every episode ends by success (terminated) or by the step limit (truncated), exactly once.
    ends = dataset.terminated | dataset.truncated
    assert ends.sum() == dataset.num_episodes
    metadata = dataset.metadata
    assert metadata["cfpred_version"].startswith("0.")
    assert json.loads(metadata["cfpred_collection_config"])["runs"] == 4


def test_dataset_is_readable_by_minari(tiny_dataset_dir: Path) -> None:
    dataset = minari.MinariDataset(tiny_dataset_dir / "data")
    assert dataset.total_episodes == 4
    episode = next(dataset.iterate_episodes())
    assert set(episode.observations) == {"image", "joints", "torques", "prev_action"}


def test_saved_simulator_state_restores_the_recorded_observation(tiny_dataset_dir: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    env = PegInHoleEnv(**dataset.env_kwargs)
    env.reset(seed=123)
    for row in (0, 7, 40):
        observation, info = env.set_state(dataset.infos["sim_state"][row])
        np.testing.assert_array_equal(observation["joints"], dataset.observations["joints"][row])
        np.testing.assert_array_equal(observation["image"], dataset.observations["image"][row])
        np.testing.assert_allclose(info["relative_pose"], dataset.infos["relative_pose"][row])
    env.close()


def test_interrupted_collection_resumes_to_the_same_dataset(tmp_path: Path, monkeypatch) -> None:
    config = CollectionConfig(runs=3, seed=5, max_steps=10)
    reference = collect(tmp_path / "reference", config, progress=False)

    out = tmp_path / "resumed"
    with monkeypatch.context() as patch:
        interrupt_collection_at(patch, 3)
        with pytest.raises(KeyboardInterrupt):
            collect(out, config, progress=False)
    assert not out.exists()  # nothing half-written at the destination
    assert len(list((tmp_path / "resumed.partial" / "shards").glob("*.npz"))) == 2
    collect(out, config, progress=False)
    assert not (tmp_path / "resumed.partial").exists()
    first, second = load_dataset(reference), load_dataset(out)
    np.testing.assert_array_equal(first.actions, second.actions)
    np.testing.assert_array_equal(first.observations["image"], second.observations["image"])

    # Killed after its dataset was in place, before its partial directory went: the same command finishes.
    (tmp_path / "resumed.partial" / "shards").mkdir(parents=True)
    written = (out / "data" / "main_data.hdf5").stat().st_mtime_ns
    assert collect(out, config, progress=False) == out
    assert not (tmp_path / "resumed.partial").exists()
    assert (out / "data" / "main_data.hdf5").stat().st_mtime_ns == written


def test_collection_refuses_existing_output_and_a_changed_configuration(tmp_path: Path, tiny_dataset_dir: Path) -> None:
    with pytest.raises(FileExistsError):
        collect(tiny_dataset_dir, CollectionConfig(runs=1), progress=False)
    (tmp_path / "not_a_dataset").mkdir()
    with pytest.raises(FileExistsError, match="already exists"):
        collect(tmp_path / "not_a_dataset", CollectionConfig(runs=1), progress=False)
    partial = tmp_path / "x.partial"
    partial.mkdir()
    (partial / "collection_config.json").write_text('{"runs": 99}')
    with pytest.raises(ValueError, match="another configuration"):
        collect(tmp_path / "x", CollectionConfig(runs=1), progress=False)


def test_loading_a_missing_directory_says_so(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        load_dataset(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="main_data.hdf5"):
        load_dataset(tmp_path / "empty")


def test_the_recorded_digests_are_the_loaded_ones_and_missing_ones_are_named(
    tmp_path: Path, tiny_dataset_dir: Path
) -> None:
    assert recorded_digests(tiny_dataset_dir) == load_dataset(tiny_dataset_dir).metadata[DIGESTS_KEY]
    with pytest.raises(DatasetError, match="could not be read as a dataset's metadata"):
        recorded_digests(tmp_path)
    stripped = tmp_path / "stripped"
    shutil.copytree(tiny_dataset_dir, stripped)
    metadata_file = stripped / "data" / "metadata.json"
    metadata = json.loads(metadata_file.read_text())
    del metadata[DIGESTS_KEY]
    metadata_file.write_text(json.dumps(metadata))
    with pytest.raises(DatasetError, match="lacks the episodes' digests"):
        recorded_digests(stripped)


def test_loading_a_truncated_file_says_so(tmp_path: Path, tiny_dataset_dir: Path) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(tiny_dataset_dir, broken)
    data_file = broken / "data" / "main_data.hdf5"
    data_file.write_bytes(data_file.read_bytes()[: data_file.stat().st_size // 3])
    with pytest.raises(DatasetError, match="main_data.hdf5 does not match the digest"):
        load_dataset(broken)


def test_bad_collection_config_raises() -> None:
    with pytest.raises(ValueError, match="pbvs_fraction"):
        CollectionConfig(pbvs_fraction=1.5)
    with pytest.raises(ValueError, match="runs"):
        CollectionConfig(runs=0)
    with pytest.raises(ValueError, match=r"handover_fraction must be in \[0, 1 - pbvs_fraction\] = \[0, 0.5\]"):
        CollectionConfig(handover_fraction=0.6)
    with pytest.raises(ValueError, match="handover_steps"):
        CollectionConfig(handover_steps=(-1, 5))


def test_handover_runs_are_named_and_hand_over(tmp_path: Path) -> None:
    config = CollectionConfig(
        runs=4, seed=1, max_steps=12, pbvs_fraction=0.25, handover_fraction=0.5, handover_steps=(4, 4)
    )
    assert sorted(config.controller_names()) == ["pbvs", "pbvs_then_random", "pbvs_then_random", "random"]
    # Without handover runs the controller order is the one datasets had before the option existed.
    assert CollectionConfig(runs=10).controller_names() == [
        "pbvs",
        "random",
        "pbvs",
        "random",
        "pbvs",
        "random",
        "random",
        "pbvs",
        "random",
        "pbvs",
    ]
    dataset = load_dataset(collect(tmp_path / "handover", config, progress=False))
    assert sorted(dataset.episode_controllers) == sorted(config.controller_names())
    # After the handover the random controller's box (0.2 by default) bounds every action; PBVS's does not.
    for episode in np.flatnonzero(dataset.episode_controllers == "pbvs_then_random"):
        actions = dataset.actions[dataset.episode_index == episode]
        assert np.abs(actions[4:]).max() <= config.random_max_action + 1e-6
        assert np.abs(actions[:4]).max() > config.random_max_action


def test_differences_from_a_stored_config_fill_fields_added_later_with_their_defaults() -> None:
    stored = CollectionConfig(runs=40, seed=3)
    as_stored = json.loads(json.dumps(dataclasses.asdict(stored)))
    older = {key: value for key, value in as_stored.items() if key not in ("handover_fraction", "handover_steps")}
    assert stored.differences_from(json.dumps(as_stored)) == {}
    assert stored.differences_from(json.dumps(older)) == {}  # written before the handover fields existed
    wanted = CollectionConfig(runs=40, seed=3, handover_fraction=0.25, handover_steps=(5, 9))
    assert wanted.differences_from(json.dumps(older)) == {
        "handover_fraction": (0.0, 0.25),
        "handover_steps": ([10, 40], [5, 9]),
    }


def test_the_stored_config_holds_the_scene_and_a_changed_scene_is_a_difference(tiny_dataset_dir: Path) -> None:
    stored = load_dataset(tiny_dataset_dir).metadata["cfpred_collection_config"]
    assert json.loads(stored)["scene"] == json.loads(json.dumps(dataclasses.asdict(SceneConfig())))
    config = CollectionConfig(runs=4, seed=0, max_steps=30)
    assert config.differences_from(stored) == {}
    other_scene = json.loads(stored)
    other_scene["scene"] = {**other_scene["scene"], "chamfer": 0.0}
    assert list(config.differences_from(json.dumps(other_scene))) == ["scene"]


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("cfpred_env_id", "cfpred/PegInHole-v0", "collected in 'cfpred/PegInHole-v0'"),
        ("cfpred_format_version", 0, "format version 0"),
    ],
)
def test_a_dataset_of_another_env_version_or_format_is_refused(
    tmp_path: Path, tiny_dataset_dir: Path, key: str, value: object, message: str
) -> None:
    old = tmp_path / "old"
    shutil.copytree(tiny_dataset_dir, old)
    metadata_file = old / "data" / "metadata.json"
    metadata = json.loads(metadata_file.read_text())
    metadata[key] = value
    metadata_file.write_text(json.dumps(metadata))
    with pytest.raises(DatasetError, match="metadata.json does not match the digest"):
        load_dataset(old)
    reseal(old)  # as a cfpred of that env or format would have written it
    with pytest.raises(DatasetError, match=message):
        load_dataset(old)


def collect_interrupted(out: Path, config: CollectionConfig, monkeypatch) -> OfflineDataset:
    """The dataset of ``config`` collected into ``out`` by a run interrupted after two episodes, then resumed."""
    with monkeypatch.context() as patch:
        interrupt_collection_at(patch, 3)
        with pytest.raises(KeyboardInterrupt):
            collect(out, config, progress=False)
    return load_dataset(collect(out, config, progress=False))


def test_a_transition_budget_gives_each_controller_exactly_its_samples(tmp_path: Path, monkeypatch) -> None:
    config = CollectionConfig(transitions_per_controller=45, seed=2, max_steps=20)
    dataset = load_dataset(collect(tmp_path / "budget", config, progress=False))
    for name in ("pbvs", "random"):
        episodes = np.flatnonzero(dataset.episode_controllers == name)
        assert np.isin(dataset.episode_index, episodes).sum() == 45
    random_lengths = np.bincount(dataset.episode_index)[dataset.episode_controllers == "random"]
    assert sorted(random_lengths) == [5, 20, 20]  # the last random run is cut at the budget
    assert dataset.truncated.sum() >= 3 and dataset.num_episodes >= 5

    resumed = collect_interrupted(tmp_path / "resumed", config, monkeypatch)
    assert np.array_equal(resumed.actions, dataset.actions)
    assert list(resumed.episode_controllers) == list(dataset.episode_controllers)


def test_handovers_within_a_budget_give_each_controller_exactly_its_actions(tmp_path: Path, monkeypatch) -> None:
    config = CollectionConfig(
        transitions_per_controller=80, seed=4, max_steps=20, handover_fraction=0.5, handover_steps=(3, 8)
    )
    dataset = load_dataset(collect(tmp_path / "budget", config, progress=False))
    lengths = np.bincount(dataset.episode_index)
    handovers = dataset.episode_handover_steps
    handing_over = dataset.episode_controllers == "pbvs_then_random"
    assert handing_over.sum() >= 2 and np.all((handovers[handing_over] >= 3) & (handovers[handing_over] <= 8))
    assert np.all(handovers[~handing_over] == -1)
    pbvs_before = np.minimum(handovers, lengths)[handing_over].sum()
    assert lengths[dataset.episode_controllers == "pbvs"].sum() + pbvs_before == 80
    assert lengths[dataset.episode_controllers == "random"].sum() + lengths[handing_over].sum() - pbvs_before == 80
    resumed = collect_interrupted(tmp_path / "resumed", config, monkeypatch)  # the same plan again
    assert np.array_equal(resumed.actions, dataset.actions)
    assert np.array_equal(resumed.episode_handover_steps, handovers)


def test_a_transition_budget_refuses_fractions_and_runs_alongside() -> None:
    with pytest.raises(ValueError, match="leave pbvs_fraction at its default 0.5, got 0.25"):
        CollectionConfig(transitions_per_controller=100, pbvs_fraction=0.25)
    with pytest.raises(ValueError, match="transitions_per_controller must be >= 0"):
        CollectionConfig(transitions_per_controller=-1)


def test_an_edited_episode_count_and_non_finite_values_are_refused(tmp_path: Path, tiny_dataset_dir: Path) -> None:
    edited = tmp_path / "edited"
    shutil.copytree(tiny_dataset_dir, edited)
    metadata_file = edited / "data" / "metadata.json"
    metadata = json.loads(metadata_file.read_text())
    metadata["total_episodes"] = 3
    metadata_file.write_text(json.dumps(metadata))
    reseal(edited)  # the manifest refuses any edit; this is the check behind it
    with pytest.raises(DatasetError, match="metadata count 3 episodes .* its data file holds 4"):
        load_dataset(edited)

    import h5py

    poisoned = tmp_path / "poisoned"
    shutil.copytree(tiny_dataset_dir, poisoned)
    with h5py.File(poisoned / "data" / "main_data.hdf5", "r+") as file:
        file["episode_1"]["infos"]["relative_pose"][3, 0] = np.nan
    reseal(poisoned)
    with pytest.raises(DatasetError, match=r"episodes \[1\] do not match the digests recorded at collection"):
        load_dataset(poisoned)
    # As if the NaN had come from the simulator at collection time: the digests agree, the values do not pass.
    metadata_file = poisoned / "data" / "metadata.json"
    metadata = json.loads(metadata_file.read_text())
    metadata[DIGESTS_KEY] = [episode_digest(e) for e in minari.MinariDataset(poisoned / "data").iterate_episodes()]
    metadata_file.write_text(json.dumps(metadata))
    reseal(poisoned)
    with pytest.raises(DatasetError, match=r"episode 1: infos/relative_pose contains non-finite values"):
        load_dataset(poisoned)


@pytest.mark.parametrize(
    "array", ["observations/image", "observations/torques", "actions", "infos/relative_pose", "infos/sim_state"]
)
def test_bytes_overwritten_inside_an_array_are_detected(tmp_path: Path, tiny_dataset_dir: Path, array: str) -> None:
    import h5py

    damaged = tmp_path / "damaged"
    shutil.copytree(tiny_dataset_dir, damaged)
    data_file = damaged / "data" / "main_data.hdf5"
    with h5py.File(data_file, "r") as file:
        stored = file["episode_2"][array]
        chunk = stored.id.get_chunk_info(0) if stored.chunks else None
        offset, size = (
            (chunk.byte_offset, chunk.size) if chunk else (stored.id.get_offset(), stored.id.get_storage_size())
        )
    assert offset is not None and size > 16  # where the array's (first chunk's) bytes lie in the file
    data = bytearray(data_file.read_bytes())
    position = offset + size // 2
    data[position : position + 8] = bytes(255 - b for b in data[position : position + 8])
    data_file.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="main_data.hdf5 does not match the digest"):
        load_dataset(damaged)
    reseal(damaged)  # the episodes' own digests, behind the manifest's
    with pytest.raises(DatasetError, match=r"episodes \[2\] do not match the digests|could not be read"):
        load_dataset(damaged)
