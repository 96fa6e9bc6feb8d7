"""Shared fixtures: small real environments (real MuJoCo physics and renderer)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from cfpred.envs.peg_in_hole import PegInHoleEnv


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
