"""The learners' device: names checked in the configs, a missing GPU refused with what to install, the CPU
default unchanged, and (on a machine with a GPU only) the GVF learner on it."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest
import torch
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.devices import DeviceUnavailableError, check_device_name, torch_device, use_jax_device
from cfpred.gvf import GVFTrainConfig
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.rl.config import PolicyTrainConfig

HAS_TORCH_GPU = torch.cuda.is_available()
HAS_JAX_GPU = any(device.platform == "gpu" for device in jax.devices())


@pytest.mark.parametrize("name", ["cpu", "cuda", "cuda:0", "cuda:3"])
def test_device_names_as_torch_writes_them_are_taken(name: str) -> None:
    assert check_device_name(name) == name
    assert GVFTrainConfig(device=name).device == name


@pytest.mark.parametrize("name", ["gpu", "CUDA", "cuda:", "cuda:x", "", "mps"])
def test_every_learners_config_refuses_another_device_name(name: str) -> None:
    for make in (
        lambda: GVFTrainConfig(device=name),
        lambda: RepresentationTrainConfig(kind="pose", device=name),
        lambda: PolicyTrainConfig(state="true_pose", reward="terminal", device=name),
    ):
        with pytest.raises(ValueError, match="device must be 'cpu', 'cuda' or 'cuda:N'"):
            make()


def test_the_cpu_is_every_learners_default() -> None:
    assert GVFTrainConfig().device == RepresentationTrainConfig(kind="pose").device == "cpu"
    assert PolicyTrainConfig(state="true_pose", reward="terminal").device == "cpu"
    assert torch_device("cpu") == torch.device("cpu")


@pytest.mark.skipif(HAS_TORCH_GPU, reason="this machine has a GPU torch can use")
def test_a_gpu_torch_does_not_have_is_refused_with_what_to_install() -> None:
    with pytest.raises(DeviceUnavailableError, match="install its CUDA build|torch sees 0 GPU"):
        torch_device("cuda")


@pytest.mark.skipif(HAS_JAX_GPU, reason="this machine has a GPU JAX can use")
def test_a_gpu_jax_does_not_have_is_refused_with_what_to_install() -> None:
    with pytest.raises(DeviceUnavailableError, match=r"install jax\[cuda13\]"):
        use_jax_device("cuda")
    use_jax_device("cpu")
    assert jax.numpy.zeros(1).devices() == {jax.devices("cpu")[0]}


@pytest.mark.skipif(HAS_TORCH_GPU, reason="this machine has a GPU torch can use")
def test_train_gvf_on_a_missing_gpu_ends_in_one_line_and_writes_nothing(tiny_dataset_dir: Path, tmp_path) -> None:
    out = tmp_path / "gvf"
    result = CliRunner().invoke(
        cli, ["train-gvf", "--dataset", str(tiny_dataset_dir), "--out", str(out), "--steps", "2", "--device", "cuda"]
    )
    assert result.exit_code == 2 and "device 'cuda'" in result.output and "Traceback" not in result.output
    assert not (out / "model.pt").exists()


@pytest.mark.skipif(not HAS_TORCH_GPU, reason="needs a GPU that torch can use")
def test_the_gvf_learner_on_a_gpu_learns_what_it_learns_on_the_cpu(tiny_dataset_dir: Path, tmp_path) -> None:
    """Without the correction, so that no resampling draw can flip on a last bit: the same updates, in the
    GPU's rounding."""
    from cfpred.data import load_dataset
    from cfpred.gvf import train_gvf

    dataset = load_dataset(tiny_dataset_dir)
    settings = {"steps": 20, "batch_size": 16, "correction": "none", "holdout_fraction": 0.25}
    models = {
        device: train_gvf(dataset, tmp_path / device, GVFTrainConfig(device=device, **settings), progress=False)
        for device in ("cpu", "cuda")
    }
    states = {key: dataset.observations[key][:8] for key in ("image", "joints", "prev_action")}
    assert next(models["cuda"].parameters()).device.type == "cpu"  # saved and read on the CPU
    np.testing.assert_allclose(models["cuda"].predict(states), models["cpu"].predict(states), rtol=1e-2, atol=1e-3)


@pytest.mark.skipif(not HAS_JAX_GPU, reason="needs a GPU that JAX can use")
def test_a_policy_run_with_its_learner_on_a_gpu_trains_and_saves_its_policy(tmp_path: Path) -> None:
    from cfpred.rl.train import train_policy
    from tests.configs import small_run

    summary = train_policy(
        small_run(state="true_pose", reward="oracle", device="cuda"), tmp_path / "run", progress=False
    )
    assert summary["steps"] == 200 and (tmp_path / "run" / "policy.msgpack").stat().st_size > 0
