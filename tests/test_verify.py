"""``cfpred verify`` and the digests behind it: what was written is what is read, or a clear error."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.gvf import GVFModelError, load
from cfpred.rl.train import train_policy
from tests.configs import small_run


def _flip_a_byte_in_the_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _verify(path: Path):
    return CliRunner().invoke(cli, ["verify", str(path)])


def test_a_dataset_and_a_model_verify_and_a_damaged_copy_does_not(
    tiny_dataset_dir: Path, tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    result = _verify(tiny_dataset_dir)
    assert result.exit_code == 0 and "4 episodes" in result.output and "digest" in result.output
    result = _verify(tiny_gvf_dir)
    assert result.exit_code == 0 and "GVF model" in result.output
    damaged = tmp_path / "gvf"
    shutil.copytree(tiny_gvf_dir, damaged)
    _flip_a_byte_in_the_middle(damaged / "model.pt")
    result = _verify(damaged)
    assert result.exit_code == 1 and "model.pt does not match the digest" in result.output
    with pytest.raises(GVFModelError, match="does not match the digest"):
        load(damaged)


def test_a_run_verifies_and_a_damaged_checkpoint_is_neither_verified_nor_resumed(
    tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    config = small_run(gvf=str(tiny_gvf_dir))
    run = tmp_path / "run"
    train_policy(config, run, progress=False)
    result = _verify(run)
    assert result.exit_code == 0 and "(finished)" in result.output and "policy, summary and checkpoint" in result.output
    _flip_a_byte_in_the_middle(run / "checkpoint" / "replay_buffer.pkl")
    result = _verify(run)
    assert result.exit_code == 1 and "replay_buffer.pkl does not match the digest" in result.output
    with pytest.raises(ValueError, match="replay_buffer.pkl does not match the digest"):
        train_policy(config, run, resume=True, progress=False)
    _flip_a_byte_in_the_middle(run / "policy.msgpack")
    assert "policy.msgpack does not match the digest" in _verify(run).output


def test_verify_says_what_it_cannot_check(tmp_path: Path) -> None:
    result = _verify(tmp_path)
    assert result.exit_code == 1 and "none of what cfpred writes" in result.output
