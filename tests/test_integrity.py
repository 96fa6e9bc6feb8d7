"""Nothing silently wrong: every file that decides a later result is checked, every output says what it is.

Each test here is a case that cfpred once accepted silently or broke on (damaged checkpoints resumed,
edited configs and logs verified, one stage written over another's directory, a lock dodged through a
symlink, a huge value that ate the machine, a damaged collection shard that stopped every rerun).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.data import CollectionConfig, DatasetError, collect, load_dataset
from cfpred.files import DirectoryLockedError, directory_lock
from cfpred.gvf import GVFModelError, GVFTrainConfig, load, train_gvf
from cfpred.gvf.model import read_config
from cfpred.manifest import ManifestError
from cfpred.rl.train import PolicyTrainConfig, train_policy
from tests.configs import small_run
from tests.data.interrupt import interrupt_collection_at
from tests.manifests import as_killed_mid_run
from tests.rl.interrupt import interrupt_training_at


def _run_config(gvf: Path, **overrides) -> PolicyTrainConfig:
    return small_run(gvf=str(gvf), **overrides)


def _invoke(*arguments: str):
    return CliRunner().invoke(cli, list(arguments))


def _edit_json(path: Path, key: str, value) -> None:
    document = json.loads(path.read_text())
    document[key] = value
    path.write_text(json.dumps(document))


GVF_CONFIG = GVFTrainConfig(steps=20, batch_size=16, discriminator_warmup_steps=5, checkpoint_interval=10)


@pytest.mark.parametrize("fraction", [0.01, 0.05, 0.2, 0.35, 0.65])
def test_a_damaged_gvf_checkpoint_is_not_resumed(tiny_dataset_dir: Path, tmp_path: Path, fraction: float) -> None:
    out = tmp_path / "gvf"
    train_gvf(load_dataset(tiny_dataset_dir), out, GVF_CONFIG, progress=False)
    for name in ("model.pt", "config.json", "manifest.json"):  # as a kill before the model was written
        (out / name).unlink()
    checkpoint = out / "checkpoint.pt"
    data = bytearray(checkpoint.read_bytes())
    data[int(len(data) * fraction)] ^= 0xFF
    checkpoint.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checkpoint.pt does not match the digest sealed into it"):
        train_gvf(load_dataset(tiny_dataset_dir), out, GVF_CONFIG, progress=False)


def test_an_edited_checkpoint_state_is_neither_verified_nor_resumed(tiny_gvf_dir: Path, tmp_path: Path, monkeypatch):
    run = tmp_path / "run"
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 150)  # killed after its checkpoint at step 100
        with pytest.raises(KeyboardInterrupt):
            train_policy(_run_config(tiny_gvf_dir), run, progress=False)
    assert "checkpoint at step 100" in _invoke("verify", str(run)).output
    _edit_json(run / "checkpoint" / "state.json", "steps", 50)
    result = _invoke("verify", str(run))
    assert result.exit_code == 1 and "state.json does not match the digest" in result.output
    with pytest.raises(ManifestError, match="state.json does not match the digest"):
        train_policy(_run_config(tiny_gvf_dir), run, resume=True, progress=False)


def test_edited_configs_summaries_and_logs_are_refused(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_policy(_run_config(tiny_gvf_dir), run, progress=False)
    edits = {
        "config.json": lambda path: _edit_json(path, "observation_size", 1),
        "summary.json": lambda path: _edit_json(path, "final_success_rate_100", 1.0),
        "episodes.csv": lambda path: path.write_text("\n".join(path.read_text().splitlines()[:-1]) + "\n"),
    }
    for name, edit in edits.items():
        copy = tmp_path / f"edited-{name}"
        shutil.copytree(run, copy)
        edit(copy / name)
        result = _invoke("verify", str(copy))
        assert result.exit_code == 1 and f"{name} does not match the digest" in result.output, name
    copy = tmp_path / "edited-lam"
    shutil.copytree(run, copy)
    as_killed_mid_run(copy)
    config = json.loads((copy / "config.json").read_text())
    config["config"]["lam"] = 3.0
    (copy / "config.json").write_text(json.dumps(config))
    with pytest.raises(ManifestError, match="config.json does not match the digest"):
        train_policy(_run_config(tiny_gvf_dir), copy, resume=True, progress=False)


def test_an_edited_gvf_config_steers_no_later_stage(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    gvf = tmp_path / "gvf"
    shutil.copytree(tiny_gvf_dir, gvf)
    config = json.loads((gvf / "config.json").read_text())
    config["dataset"]["env_kwargs"]["randomize_slot"] = False
    (gvf / "config.json").write_text(json.dumps(config))
    result = _invoke("verify", str(gvf))
    assert result.exit_code == 1 and "config.json does not match the digest" in result.output
    with pytest.raises(GVFModelError, match="config.json does not match the digest"):
        train_policy(_run_config(gvf), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


def test_an_edited_dataset_config_is_refused(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    dataset = tmp_path / "dataset"
    shutil.copytree(tiny_dataset_dir, dataset)
    metadata_file = dataset / "data" / "metadata.json"
    metadata = json.loads(metadata_file.read_text())
    kwargs = json.loads(metadata["cfpred_env_kwargs"])
    metadata["cfpred_env_kwargs"] = json.dumps({**kwargs, "randomize_slot": not kwargs.get("randomize_slot", True)})
    metadata_file.write_text(json.dumps(metadata))
    with pytest.raises(DatasetError, match="metadata.json does not match the digest"):
        load_dataset(dataset)


def test_no_command_writes_into_another_kind_of_directory(
    tiny_dataset_dir: Path, tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    gvf = tmp_path / "gvf"
    shutil.copytree(tiny_gvf_dir, gvf)
    before = {path.name: path.read_bytes() for path in gvf.iterdir() if path.is_file()}
    for resume in (False, True):
        with pytest.raises(ManifestError, match="holds a GVF model"):
            train_policy(_run_config(tiny_gvf_dir), gvf, resume=resume, progress=False)
    run = tmp_path / "run"
    train_policy(_run_config(tiny_gvf_dir), run, progress=False)
    with pytest.raises(ManifestError, match="holds a policy run"):
        train_gvf(load_dataset(tiny_dataset_dir), run, GVF_CONFIG, progress=False)
    for out in (tiny_dataset_dir, run):
        result = _invoke("train-gvf", "--dataset", str(tiny_dataset_dir), "--out", str(out), "--steps", "2")
        assert result.exit_code != 0 and "cannot be written there" in result.output
    with pytest.raises(ManifestError, match="holds a GVF model"):
        collect(gvf, CollectionConfig(runs=1, max_steps=5), progress=False)
    assert {path.name: path.read_bytes() for path in gvf.iterdir() if path.is_file()} == before
    load(gvf)
    load_dataset(tiny_dataset_dir)


def test_resume_needs_a_run_to_resume(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        train_policy(_run_config(tiny_gvf_dir), tmp_path / "missing", resume=True, progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="holds no policy run"):
        train_policy(_run_config(tiny_gvf_dir), tmp_path / "empty", resume=True, progress=False)
    assert not any((tmp_path / "empty").iterdir())


def test_a_symlink_meets_the_same_lock(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "run")
    with directory_lock(tmp_path / "run"):
        with pytest.raises(DirectoryLockedError), directory_lock(tmp_path / "link"):
            pass
        with pytest.raises(DirectoryLockedError), directory_lock(tmp_path / "sub" / ".." / "run"):
            pass


def test_huge_values_are_refused_before_anything_is_allocated(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    result = _invoke("collect", "--out", str(tmp_path / "huge"), "--runs", "99999999999999999999999")
    assert result.exit_code == 2 and "choose a smaller --runs" in result.output
    assert not (tmp_path / "huge.partial").exists()
    with pytest.raises(ValueError, match="--batch-size 100000 is more than the"):
        train_gvf(load_dataset(tiny_dataset_dir), tmp_path / "gvf", GVFTrainConfig(batch_size=100_000), progress=False)
    config = PolicyTrainConfig(state="true_pose", reward="oracle", buffer_size=10**13)
    with pytest.raises(ValueError, match="--buffer-size 10,000,000,000,000 needs"):
        train_policy(config, tmp_path / "run", progress=False)
    result = _invoke("collect", "--out", str(tmp_path / "x"), "--seed", "-1")
    assert result.exit_code == 2 and "--seed" in result.output


def test_a_damaged_collection_shard_is_collected_again(tmp_path: Path, monkeypatch) -> None:
    config = CollectionConfig(runs=3, seed=5, max_steps=10)
    reference = load_dataset(collect(tmp_path / "reference", config, progress=False))
    out = tmp_path / "resumed"
    with monkeypatch.context() as patch:
        interrupt_collection_at(patch, 3)
        with pytest.raises(KeyboardInterrupt):
            collect(out, config, progress=False)
    shard = tmp_path / "resumed.partial" / "shards" / "episode_00001.npz"
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    resumed = load_dataset(collect(out, config, progress=False))
    np.testing.assert_array_equal(resumed.actions, reference.actions)
    np.testing.assert_array_equal(resumed.observations["image"], reference.observations["image"])


def test_identical_runs_write_identical_checkpoints_and_resolved_paths(
    tiny_dataset_dir: Path, tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    for name in ("a", "b"):
        train_policy(_run_config(tiny_gvf_dir, steps=100), tmp_path / name, progress=False)
    for path in sorted((tmp_path / "a" / "checkpoint").iterdir()):
        if path.name not in ("state.json", "manifest.json"):  # the state holds the run's wall-clock time
            assert path.read_bytes() == (tmp_path / "b" / "checkpoint" / path.name).read_bytes(), path.name
    states = [json.loads((tmp_path / name / "checkpoint" / "state.json").read_text()) for name in ("a", "b")]
    assert [{**state, "wall_seconds": 0} for state in states[:1]] == [{**states[1], "wall_seconds": 0}]
    monkeypatch.chdir(tiny_dataset_dir.parent)
    train_gvf(
        load_dataset(tiny_dataset_dir), tmp_path / "gvf", GVF_CONFIG, dataset_path=tiny_dataset_dir.name, progress=False
    )
    assert read_config(tmp_path / "gvf")["dataset"]["path"] == str(tiny_dataset_dir.resolve())
