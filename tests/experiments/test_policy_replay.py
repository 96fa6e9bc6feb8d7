"""The policy replay reports how each episode ended and psi's error there, reproducibly."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cfpred.experiments.policy_replay import replay_policy, report
from cfpred.rl.train import train_policy
from tests.configs import small_run


def test_replay_reports_each_episode_for_every_gvf(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_policy(
        small_run(
            gvf=str(tiny_gvf_dir), steps=150, batch_size=16, eval_interval=150, checkpoint_interval=150, buffer_size=500
        ),
        run,
        progress=False,
    )
    copy = tmp_path / "same_gvf"
    shutil.copytree(tiny_gvf_dir, copy)

    rows = replay_policy(run, episodes=2, tail=5, other_gvfs=(copy,))
    assert [r["episode"] for r in rows] == [0, 1]
    for row in rows:
        assert 1 <= row["steps"] <= 100 and 0 < row["alpha"] <= 1 and 0 <= row["peg_contact"] <= 1
        assert np.isfinite([row["depth"], row["lateral"]]).all()
        errors = row["psi_error"]
        assert set(errors) == {str(tiny_gvf_dir), str(copy)}
        assert errors[str(tiny_gvf_dir)] == pytest.approx(errors[str(copy)]) and errors[str(copy)] >= 0
    assert replay_policy(run, episodes=2, tail=5, other_gvfs=(copy,)) == rows  # seeded: the same episodes
    assert "successes: " in report(rows)


def test_replay_needs_a_finished_run(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not a finished run"):
        replay_policy(tmp_path)
