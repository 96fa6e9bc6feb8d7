"""Shared fixtures: small real environments (real MuJoCo physics and renderer)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _share_jax_compilations() -> None:
    """Points JAX at one compilation cache for the session: this process and every process it starts
    (Ray workers, parallel learners) inherit it through the environment.

    The suite builds the same small agents dozens of times, and XLA would compile each one anew (about a
    third of the SBX tests' time). A cached executable is the one a fresh compilation would give, so the
    results are unchanged. The cache is new for each session and removed at its end, so a run is timed cold.
    """
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return
    directory = tempfile.mkdtemp(prefix="cfpred-test-jax-cache-")
    atexit.register(shutil.rmtree, directory, ignore_errors=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = directory
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"


def _one_core_per_worker() -> None:
    """Pins each pytest-xdist worker (``make test`` runs two) to a core of its own, before torch or JAX
    sizes its thread pools, so that two workers do not each run two threads on two cores.

    The tests marked ``two_cores`` need both cores and run after the others, alone (see the Makefile).
    """
    worker = os.environ.get("PYTEST_XDIST_WORKER")  # "gw0", "gw1", ... under xdist, else unset
    if worker is None:
        return
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[int(worker.removeprefix("gw")) % len(cores)]})


_share_jax_compilations()
_one_core_per_worker()

import pytest  # after the environment that JAX reads when it is imported

from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.threads import use_available_cores

use_available_cores()  # one torch and one XLA thread on a worker's one core


@pytest.fixture
def env() -> PegInHoleEnv:
    """A default env (84 x 84 image), closed after the test."""
    environment = PegInHoleEnv()
    yield environment
    environment.close()


@pytest.fixture
def env_no_image() -> PegInHoleEnv:
    """An env without the image, for tests of dynamics only."""
    environment = PegInHoleEnv(observe_image=False)
    yield environment
    environment.close()


@pytest.fixture(scope="session")
def tiny_dataset_dir(tmp_path_factory):
    """A real dataset of 4 short runs (2 PBVS, 2 random), collected once per test session."""
    from cfpred.data import CollectionConfig, collect

    out = tmp_path_factory.mktemp("data") / "tiny"
    collect(out, CollectionConfig(runs=4, seed=0, max_steps=30), progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_gvf_dir(tiny_dataset_dir, tmp_path_factory):
    """A GVF model trained for a few steps on the tiny dataset (real images, real learner)."""
    from cfpred.data import load_dataset
    from cfpred.gvf import GVFTrainConfig, train_gvf

    out = tmp_path_factory.mktemp("gvf") / "tiny"
    config = GVFTrainConfig(
        steps=20,
        batch_size=16,
        discriminator_warmup_steps=5,
        rho_refresh_interval=10,
        checkpoint_interval=10,
        holdout_fraction=0.25,
    )
    train_gvf(load_dataset(tiny_dataset_dir), out, config, progress=False)
    return out


@pytest.fixture(scope="session")
def success_dataset(tmp_path_factory) -> Path:
    """Three PBVS runs long enough to insert: success images and failure images (collected once per worker)."""
    from cfpred.data import CollectionConfig, collect, load_dataset

    out = tmp_path_factory.mktemp("data") / "pbvs"
    collect(out, CollectionConfig(runs=3, pbvs_fraction=1.0, max_steps=100, seed=0), progress=False)
    assert load_dataset(out).infos["is_success"].any()
    return out
