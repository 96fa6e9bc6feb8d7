"""The horizon probe: a psi policy's success with each discount's predictions held at their mean."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.experiments.horizons import probe_horizons, report
from cfpred.rl.train import train_policy
from tests.configs import small_run


@pytest.fixture(scope="module")
def psi_run(tiny_gvf_dir: Path, tmp_path_factory) -> Path:
    """A finished 150-step run on [psi, F] of the tiny GVF."""
    out = tmp_path_factory.mktemp("run") / "psi"
    config = small_run(gvf=str(tiny_gvf_dir), steps=150)
    train_policy(config, out, progress=False)
    return out


def test_each_discount_is_held_on_the_same_episodes_and_the_table_counts_the_losses(
    psi_run: Path, tmp_path: Path, monkeypatch
) -> None:
    held_features: list[np.ndarray] = []
    from cfpred.experiments import horizons

    original = horizons.deterministic

    def recording(agent):
        policy = original(agent)

        def act(observation, info):
            held_features.append(np.asarray(observation)[:24].copy())
            return policy(observation, info)

        return act

    monkeypatch.setattr(horizons, "deterministic", recording)
    probe = probe_horizons(psi_run, episodes=2, seed=3)
    assert [row["held"] for row in probe["rows"]] == [None, 0.0, 0.5, 0.9, 0.95]
    assert all(len(row["successes"]) == 2 for row in probe["rows"])
    features = np.array(held_features)
    steps = len(features) // 5  # the same seeded episodes each time: equally long when nothing is learnt
    mean = features[:steps].mean(axis=0)
    for index, gamma_block in enumerate(range(0, 24, 6), start=1):
        held = features[index * steps : (index + 1) * steps]
        block = held[:, gamma_block : gamma_block + 6]
        np.testing.assert_allclose(block, np.broadcast_to(mean[gamma_block : gamma_block + 6], block.shape), rtol=1e-5)
        others = np.delete(held, np.s_[gamma_block : gamma_block + 6], axis=1)
        assert np.ptp(others, axis=0).max() > 0  # the other horizons still follow the state
    table = report([probe])
    assert "| psi " in table and "gamma 0.95" in table and "mean success over 1 runs" in table

    saved = tmp_path / "probe.json"
    result = CliRunner().invoke(
        cli, ["experiment", "horizon-probe", str(psi_run), "--episodes", "1", "--json", str(saved)]
    )
    assert result.exit_code == 0, result.output
    again = CliRunner().invoke(cli, ["experiment", "horizon-probe", "--from", str(saved)])
    assert again.exit_code == 0 and again.output == result.output
    assert json.loads(saved.read_text())["probes"][0]["episodes"] == 1


def test_a_run_on_another_state_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "true_pose"
    config = small_run(state="true_pose", reward="oracle", steps=120)
    train_policy(config, out, progress=False)
    with pytest.raises(ValueError, match="the horizon probe reads a psi policy's"):
        probe_horizons(out, episodes=1)
    result = CliRunner().invoke(cli, ["experiment", "horizon-probe"])
    assert result.exit_code == 2 and "finished psi runs" in result.output
