"""The pipeline runs every stage at tiny sizes, writes its report, and a rerun skips what is done."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
import pytest

from cfpred.data import CollectionConfig
from cfpred.experiments.pipeline import PROFILES, PipelineProfile, run_pipeline
from cfpred.gvf import GVFTrainConfig

TINY = PipelineProfile(
    collection=CollectionConfig(runs=4),
    gvf=GVFTrainConfig(steps=20),
    policy={"steps": 300, "eval_interval": 300, "train_freq": 2, "gradient_steps": 4, "learning_starts": 100,
            "batch_size": 32},
    eval_states=3,
    eval_rollouts=2,
    eval_horizon=5,
    prior_data=True,
    parallel=False,
)  # fmt: skip


def test_pipeline_writes_the_report_and_resumes(tmp_path: Path, monkeypatch) -> None:
    summary = run_pipeline(tmp_path, TINY, seed=0)
    report = tmp_path / "report"
    for name in ("success_rate.png", "rollout.gif", "gvf_evaluation.json", "summary.json"):
        assert (report / name).is_file(), name
    assert imageio.imread(report / "success_rate.png").shape[2] in (3, 4)
    assert len(imageio.mimread(report / "rollout.gif")) > 1
    assert summary["dataset"]["episodes"] == 4
    assert [r["gamma"] for r in summary["gvf_evaluation"]] == [0.0, 0.5, 0.9, 0.95]
    assert summary["policy"]["steps"] == 300
    config = json.loads((tmp_path / "policy" / "config.json").read_text())["config"]
    assert config["prior_data"] == str(tmp_path / "dataset") and config["gradient_steps"] == 4
    assert json.loads((report / "summary.json").read_text())["policy"] == summary["policy"]

    # A rerun finds every stage done: nothing is trained again.
    def fail(*args, **kwargs):
        raise AssertionError("a finished stage ran again")

    monkeypatch.setattr("cfpred.gvf.train_gvf", fail)
    monkeypatch.setattr("cfpred.rl.train.train_policy", fail)
    monkeypatch.setattr("cfpred.data.collect", fail)
    again = run_pipeline(tmp_path, TINY, seed=0)
    assert again["policy"] == summary["policy"]


def test_a_fixed_slot_profile_fixes_the_slot_offline_and_online(tmp_path: Path) -> None:
    from dataclasses import replace

    from cfpred.data import load_dataset

    run_pipeline(tmp_path, replace(TINY, collection=replace(TINY.collection, randomize_slot=False)), seed=0)
    assert load_dataset(tmp_path / "dataset").env_kwargs["randomize_slot"] is False
    config = json.loads((tmp_path / "policy" / "config.json").read_text())["config"]
    assert config["env_kwargs"] == {"randomize_slot": False}


def test_a_dataset_collected_otherwise_is_refused_before_any_training(
    tmp_path: Path, tiny_dataset_dir: Path, monkeypatch
) -> None:
    import shutil

    from cfpred.data import DatasetError

    shutil.copytree(tiny_dataset_dir, tmp_path / "dataset")  # collected with max_steps=30
    monkeypatch.setattr("cfpred.gvf.train_gvf", lambda *args, **kwargs: pytest.fail("trained on the wrong data"))
    with pytest.raises(DatasetError, match=r"max_steps 30 \(wanted 100\).*remove"):
        run_pipeline(tmp_path, TINY, seed=0)


def test_profiles_are_sized_as_documented() -> None:
    # the paper's data: 20k PBVS and 20k random transitions
    paper, quick = PROFILES["paper"], PROFILES["quick"]
    assert paper.collection.transitions_per_controller == 20_000 and paper.policy["steps"] == 100_000
    assert quick.policy["steps"] == 80_000 and quick.collection.transitions_per_controller == 0
    for profile in PROFILES.values():  # the learner chosen over seeds: CrossQ, 2 gradient steps per env step
        assert profile.policy == {
            "steps": profile.policy["steps"],
            "algo": "crossq",
            "train_freq": 4,
            "gradient_steps": 8,
        }
        assert profile.prior_data and profile.parallel
    assert paper.collection.handover_fraction == 0.25  # 20k + 20k actions, a quarter of the runs handing over
    assert quick.collection.runs == 400 and quick.collection.handover_fraction == 0.25
    assert paper.collection.randomize_slot and quick.collection.randomize_slot
    assert (paper.gvf.steps, quick.gvf.steps) == (10_000, 5_000)
    with pytest.raises(ValueError, match="quick"):
        run_pipeline(Path("unused"), "huge")  # type: ignore[arg-type]


def test_the_horizons_where_psi_is_worse_than_a_constant_are_named_before_the_online_stage() -> None:
    from cfpred.experiments.pipeline import psi_check

    good = [{"gamma": 0.0, "r2": 0.9}, {"gamma": 0.95, "r2": 0.7}]
    assert psi_check(good) == "psi on held-out states: R^2 0.90 at gamma 0, 0.70 at gamma 0.95"
    poor = psi_check([{"gamma": 0.0, "r2": 0.9}, {"gamma": 0.9, "r2": -0.04}, {"gamma": 0.95, "r2": -0.21}])
    assert "worse than a constant at gamma 0.9, 0.95" in poor
    assert "not been found to predict" in poor  # a report, not a forecast of slow learning


def test_the_report_is_titled_from_the_runs_config() -> None:
    from cfpred.experiments.pipeline import run_title

    config = {"algo": "crossq", "state": "psi", "include_force": True, "reward": "auxiliary"}
    assert run_title(config) == "CrossQ on [psi, F] with the auxiliary reward"
    assert run_title({**config, "algo": "sac", "include_force": False}) == "SAC on [psi] with the auxiliary reward"
