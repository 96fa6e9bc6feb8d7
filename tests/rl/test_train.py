"""A tiny SAC run writes the documented run directory and resumes to the same total."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from cfpred.manifest import read_manifest, write_manifest
from cfpred.rl import train as train_module
from cfpred.rl.agents import actor_bytes
from cfpred.rl.run_dir import (
    EvalRow,
    best_evaluation,
    describes_run,
    evaluated_policy_file,
    kept_policy,
    read_evaluations,
    run_identity,
    steps_to,
)
from cfpred.rl.train import PolicyTrainConfig, train_policy
from tests.configs import small_run
from tests.manifests import as_killed_mid_run, reseal
from tests.rl.interrupt import interrupt_training_at


def _config(gvf: Path | None, **overrides) -> PolicyTrainConfig:
    gvf_dir = None if gvf is None else str(gvf)
    return small_run(gvf=gvf_dir, **{"steps": 400, "checkpoint_interval": 200, **overrides})


def test_tiny_run_writes_the_documented_run_directory(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    summary = train_policy(_config(tiny_gvf_dir), tmp_path / "run", progress=False)
    run = tmp_path / "run"
    for name in (
        "config.json",
        "episodes.csv",
        "eval.csv",
        "tensorboard",
        "checkpoint/learner.msgpack",
        "checkpoint/replay_buffer.pkl",
        "checkpoint/state.json",
        "checkpoint/manifest.json",
        "policy.msgpack",
        "manifest.json",
        "summary.json",
    ):
        assert (run / name).exists(), name
    assert summary["steps"] == 400 and summary["episodes"] == 4
    assert set(summary) >= {"final_success_rate_100", "steps", "steps_to_50", "steps_to_80", "steps_to_90"}
    config = json.loads((run / "config.json").read_text())
    assert config["config"]["seed"] == 0 and config["gvf_model_hash"] and config["observation_size"] == 31
    with open(run / "episodes.csv") as file:
        rows = list(csv.DictReader(file))
    assert [int(r["step"]) for r in rows] == [100, 200, 300, 400]
    assert set(rows[0]) == {"step", "episode", "success", "return", "length", "success_rate_100"}


@pytest.mark.parametrize(
    ("algo", "parallel"),
    [("sac", False), ("crossq", False), ("tqc", False), pytest.param("sac", True, marks=pytest.mark.two_cores)],
)
def test_interrupted_run_resumes_to_the_uninterrupted_run(
    algo: str, parallel: bool, tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    """Killed after its checkpoint at 200 steps, a resumed run ends bit for bit where an uninterrupted one does,
    with the learner in this process or in its own."""
    config = _config(tiny_gvf_dir, algo=algo, gradient_steps=2, train_freq=2, parallel=parallel)
    affinity = os.sched_getaffinity(0)
    uninterrupted = train_policy(config, tmp_path / "whole", progress=False)
    run = tmp_path / "run"
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 300)
        with pytest.raises(KeyboardInterrupt):
            train_policy(config, run, progress=False)
    assert os.sched_getaffinity(0) == affinity  # a parallel run gives its cores back, even when killed
    assert json.loads((run / "checkpoint" / "state.json").read_text())["steps"] == 200
    with pytest.raises(FileExistsError, match="--resume"):
        train_policy(config, run, progress=False)
    resumed = train_policy(config, run, resume=True, progress=False)
    assert resumed.pop("wall_seconds") > 0 and uninterrupted.pop("wall_seconds") > 0
    assert resumed == uninterrupted
    assert (run / "episodes.csv").read_text() == (tmp_path / "whole" / "episodes.csv").read_text()
    assert (run / "policy.msgpack").read_bytes() == (tmp_path / "whole" / "policy.msgpack").read_bytes()
    evaluated = sorted(path.name for path in (run / "checkpoint").glob("policy_at_*"))
    assert evaluated == [evaluated_policy_file(200), evaluated_policy_file(400)]  # the one before the kill kept
    for name in evaluated:
        assert (run / "checkpoint" / name).read_bytes() == (tmp_path / "whole" / "checkpoint" / name).read_bytes()
    with pytest.raises(ValueError, match="another configuration"):
        train_policy(_config(tiny_gvf_dir, algo=algo, lam=3.0), run, resume=True, progress=False)


def test_a_run_killed_after_its_summary_resumes_to_the_same_bytes(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    """A kill as the finished process exits: resuming reloads the last checkpoint and rewrites the policy,
    which must be the same file (flax writes dicts in insertion order; a restored network's order differs
    from a trained one's unless the bytes are canonical)."""
    run = tmp_path / "run"
    finished = train_policy(_config(tiny_gvf_dir, steps=200), run, progress=False)
    policy = (run / "policy.msgpack").read_bytes()
    (run / "summary.json").unlink()
    as_killed_mid_run(run)  # the kill came before the finished manifest
    resumed = train_policy(_config(tiny_gvf_dir, steps=200), run, resume=True, progress=False)
    assert (run / "policy.msgpack").read_bytes() == policy
    assert resumed["policy_sha256"] == finished["policy_sha256"]


def test_a_finished_run_goes_on_to_more_steps_and_says_where_it_had_ended(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    """--resume with more --steps on a finished run continues it from the checkpoint at its end: its episodes
    kept, the one cut at 250 steps left out (as a run leaves out its last, unfinished episode) and played
    again from its start, ``continued_at`` recording the end, so that it is not taken for the run that went
    to 400 steps at once; fewer steps than its checkpoint are refused."""
    run = tmp_path / "run"
    train_policy(_config(tiny_gvf_dir, steps=250), run, progress=False)
    ended = (run / "episodes.csv").read_text()
    continued = train_policy(_config(tiny_gvf_dir, steps=400), run, resume=True, progress=False)
    assert continued["steps"] == 400
    assert (run / "episodes.csv").read_text().startswith(ended)
    with open(run / "episodes.csv") as file:
        assert [int(row["step"]) for row in csv.DictReader(file)] == [100, 200, 350]
    saved = json.loads((run / "config.json").read_text())
    assert saved["config"]["steps"] == 400 and saved["config"]["continued_at"] == [250]
    assert not describes_run(saved, run_identity(_config(tiny_gvf_dir, steps=400)))
    again = train_policy(_config(tiny_gvf_dir, steps=400), run, resume=True, progress=False)  # as the CLI asks
    assert again["policy_sha256"] == continued["policy_sha256"]
    with pytest.raises(
        ValueError, match=r"whose checkpoint is at step 400: --steps 300 would end it before that; give 400 or more"
    ):
        train_policy(_config(tiny_gvf_dir, steps=300), run, resume=True, progress=False)
    with pytest.raises(ValueError, match=r"continued_at must rise"):
        _config(tiny_gvf_dir, steps=400, continued_at=(400,))


def test_an_unfinished_run_lengthened_is_the_longer_run(tiny_gvf_dir: Path, tmp_path: Path, monkeypatch) -> None:
    """Nothing before a run's end depends on its length: killed at 150 of 200 steps and resumed to 400, a run
    is the 400-step run, bit for bit."""
    longer = train_policy(_config(tiny_gvf_dir, steps=400, checkpoint_interval=100), tmp_path / "whole", progress=False)
    run = tmp_path / "run"
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 150)
        with pytest.raises(KeyboardInterrupt):
            train_policy(_config(tiny_gvf_dir, steps=200, checkpoint_interval=100), run, progress=False)
    lengthened = train_policy(
        _config(tiny_gvf_dir, steps=400, checkpoint_interval=100), run, resume=True, progress=False
    )
    assert lengthened.pop("wall_seconds") > 0 and longer.pop("wall_seconds") > 0
    assert lengthened == longer
    assert (run / "episodes.csv").read_text() == (tmp_path / "whole" / "episodes.csv").read_text()
    assert json.loads((run / "config.json").read_text())["config"]["continued_at"] == []


def test_a_kill_between_the_checkpoint_swaps_keeps_the_old_checkpoint(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_policy(_config(tiny_gvf_dir, steps=200), run, progress=False)
    as_killed_mid_run(run)
    (run / "checkpoint").rename(run / "checkpoint.old")  # as a kill after the first rename leaves it
    trainer = train_module.PolicyTrainer(_config(tiny_gvf_dir, steps=200), run)
    assert trainer.try_resume() and trainer.steps == 200


def test_bad_configurations_are_refused(tiny_gvf_dir: Path) -> None:
    for overrides, message in [
        ({"algo": "ppo"}, "unknown algo"),
        ({"gradient_steps": 0}, "gradient_steps"),
        ({"hidden_sizes": (0,)}, "hidden sizes"),
        ({"lam": float("inf")}, "lam"),
        ({"target_entropy": float("nan")}, "target_entropy"),
        ({"seed": -1}, "seed"),
    ]:
        with pytest.raises(ValueError, match=message):
            _config(tiny_gvf_dir, **overrides)


def test_a_finished_run_loads_and_acts_deterministically(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    train_policy(_config(tiny_gvf_dir, steps=200), tmp_path / "run", progress=False)
    _, env, agent = train_module.load_finished_run(tmp_path / "run")
    observation, _ = env.reset(seed=0)
    first, _ = agent.predict(observation, deterministic=True)
    second, _ = agent.predict(observation, deterministic=True)
    assert first.shape == (7,) and np.all(np.abs(first) <= 1) and np.array_equal(first, second)


def test_each_evaluation_keeps_its_actor_and_the_best_evaluated_one_loads(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    """The checkpoint holds the actor of every evaluation; ``best-evaluated`` loads the one
    :func:`best_evaluation` picks, ``final`` the last; a run without its best evaluation's actor (trained before
    cfpred kept them) and an unknown choice are refused by name."""
    run = tmp_path / "run"
    train_policy(_config(tiny_gvf_dir, eval_interval=100), run, progress=False)
    steps = [row.step for row in read_evaluations(run)]
    assert steps == [100, 200, 300, 400]
    assert sorted(p.name for p in (run / "checkpoint").glob("policy_at_*")) == [evaluated_policy_file(s) for s in steps]
    final, final_step = kept_policy(run, "final")
    assert (
        final == (run / "policy.msgpack").read_bytes() == (run / "checkpoint" / evaluated_policy_file(400)).read_bytes()
    )
    assert final_step == 400
    best = best_evaluation(read_evaluations(run))
    actor, step = kept_policy(run, "best-evaluated")
    assert step == best.step and actor == (run / "checkpoint" / evaluated_policy_file(step)).read_bytes()
    _, env, agent = train_module.load_finished_run(run, "best-evaluated")
    env.close()
    assert actor_bytes(agent) == actor
    with pytest.raises(ValueError, match="kept policy must be one of final, best-evaluated, got 'latest'"):
        kept_policy(run, "latest")  # type: ignore[arg-type]
    (run / "checkpoint" / evaluated_policy_file(step)).unlink()
    files = read_manifest(run / "checkpoint")["files"]  # type: ignore[index]
    write_manifest(run / "checkpoint", "checkpoint", [name for name in files if name != evaluated_policy_file(step)])
    reseal(run)
    with pytest.raises(ValueError, match=rf"does not keep the actor of its best evaluation \(step {step}\)"):
        train_module.load_finished_run(run, "best-evaluated")


def test_the_best_evaluation_is_the_most_successful_then_the_highest_return_then_the_latest() -> None:
    rows = [EvalRow(100, 0.9, -5.0), EvalRow(200, 1.0, -7.0), EvalRow(300, 1.0, -3.0), EvalRow(400, 0.0, -19.0)]
    assert best_evaluation(rows).step == 300
    assert best_evaluation([EvalRow(100, 1.0, -3.0), EvalRow(200, 1.0, -3.0)]).step == 200
    with pytest.raises(ValueError, match="no evaluations"):
        best_evaluation([])


def test_steps_to_threshold_needs_a_full_window() -> None:
    episodes = [{"step": 10 * i, "episode": i, "success_rate_100": 1.0 if i > 100 else 0.4} for i in range(1, 150)]
    assert steps_to(0.5, episodes) == 1010
    assert steps_to(0.3, episodes) == 1000
    assert steps_to(0.5, episodes[:90]) is None


def test_the_cli_takes_its_defaults_and_help_from_the_config() -> None:
    """The config is the one place a default or a setting's meaning is written; the command line reads both."""
    import dataclasses

    from cfpred.cli import train_policy_command
    from cfpred.cli.options import config_default, field_help

    fields = {field.name for field in dataclasses.fields(PolicyTrainConfig)}
    options = [param for param in train_policy_command.params if param.name in fields]
    assert len(options) >= 38
    for option in options:
        assert option.default == config_default(PolicyTrainConfig, option.name), option.name
        assert option.help == field_help(PolicyTrainConfig, option.name), option.name  # type: ignore[attr-defined]
    assert field_help(PolicyTrainConfig, "gvf") == (
        "Directory of the frozen GVF model; needed when the state or the reward reads psi."
    )


def test_a_true_pose_run_with_the_oracle_reward_needs_no_gvf(tmp_path: Path) -> None:
    config = _config(None, state="true_pose", reward="oracle", steps=200)
    summary = train_policy(config, tmp_path / "run", progress=False)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert summary["steps"] == 200 and saved["observation_size"] == 13 and "gvf_model_hash" not in saved
    _, env, agent = train_module.load_finished_run(tmp_path / "run")
    observation, _ = env.reset(seed=0)
    assert agent.predict(observation, deterministic=True)[0].shape == (7,)


@pytest.mark.two_cores
def test_the_parallel_learner_acts_one_update_later_than_the_synchronous_one(
    tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    """Same seed, same data until the first update is acted on; then the lag of one update shows."""
    local = train_policy(_config(tiny_gvf_dir, steps=300), tmp_path / "local", progress=False)
    parallel = train_policy(_config(tiny_gvf_dir, steps=300, parallel=True), tmp_path / "parallel", progress=False)
    assert local["steps"] == parallel["steps"] == 300
    assert (tmp_path / "local" / "policy.msgpack").read_bytes() != (
        tmp_path / "parallel" / "policy.msgpack"
    ).read_bytes()
    with open(tmp_path / "local" / "episodes.csv") as a, open(tmp_path / "parallel" / "episodes.csv") as b:
        first_local, first_parallel = next(csv.DictReader(a)), next(csv.DictReader(b))
    assert first_local == first_parallel  # the first 100 steps are warm-up: no policy acted yet


def test_prior_data_prefills_the_replay_buffer(tiny_gvf_dir: Path, tiny_dataset_dir: Path, tmp_path: Path) -> None:
    from cfpred.rl.prior import prior_transitions

    config = _config(tiny_gvf_dir, steps=100, prior_data=str(tiny_dataset_dir))
    trainer = train_module.PolicyTrainer(config, tmp_path / "run")
    expected = len(prior_transitions(tiny_dataset_dir, trainer.env, config))
    trainer._prefill()
    assert trainer.agent.replay_buffer.size() == expected > 0
    trainer.close()


def test_resume_takes_another_spelling_of_the_inputs_and_says_when_there_is_no_checkpoint(
    tiny_gvf_dir: Path, tmp_path: Path, monkeypatch, caplog
) -> None:
    first = train_policy(_config(tiny_gvf_dir, steps=100), tmp_path / "run", progress=False)
    monkeypatch.chdir(tiny_gvf_dir.parent)
    relative = _config(Path(tiny_gvf_dir.name), steps=100)
    assert train_policy(relative, tmp_path / "run", resume=True, progress=False)["steps"] == first["steps"]
    with pytest.raises(ValueError, match=r"differs in \['lam'\]"):
        train_policy(_config(tiny_gvf_dir, steps=100, lam=0.5), tmp_path / "run", resume=True, progress=False)
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 50)  # before the first checkpoint
        with pytest.raises(KeyboardInterrupt):
            train_policy(relative, tmp_path / "early", progress=False)
    assert train_policy(relative, tmp_path / "early", resume=True, progress=False)["steps"] == first["steps"]
    assert "has no checkpoint to resume from yet: starting at step 0" in caplog.text


def test_the_grasp_stays_nominal_until_the_schedules_success_rate(tmp_path: Path) -> None:
    config = _config(None, state="true_pose", reward="oracle", steps=200, grasp_schedule=0.84)
    trainer = train_module.PolicyTrainer(config, tmp_path / "run")
    try:
        trainer._apply_grasp_schedule()
        env = trainer.env.unwrapped
        for seed in range(3):
            env.reset(seed=seed)
            assert env.layout.grasp_offset == 0.0 and env.layout.grasp_tilt == 0.0
        # 100 episodes at 0.84: the next episode's grasp is drawn from the env's ranges.
        trainer.episodes = [
            {"step": 100 * i, "episode": i, "success": True, "success_rate_100": 0.84} for i in range(1, 101)
        ]
        assert trainer.grasp_randomized
        trainer._apply_grasp_schedule()
        env.reset(seed=0)
        assert env.layout.grasp_offset != 0.0 and env.layout.grasp_tilt != 0.0
    finally:
        trainer.close()
    summary = train_policy(config, tmp_path / "run", progress=False)
    assert summary["grasp_switch_step"] is None
    with open(tmp_path / "run" / "episodes.csv") as file:
        assert {row["grasp_randomized"] for row in csv.DictReader(file)} == {"False"}
    with pytest.raises(ValueError, match="grasp_schedule"):
        _config(None, state="true_pose", reward="oracle", grasp_schedule=1.5)


def test_a_run_from_before_a_new_setting_resumes(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    """A field added to PolicyTrainConfig after a run was written is at its default there: not a difference."""
    train_policy(_config(tiny_gvf_dir, steps=100), tmp_path / "run", progress=False)
    path = tmp_path / "run" / "config.json"
    saved = json.loads(path.read_text())
    del saved["config"]["grasp_schedule"]
    path.write_text(json.dumps(saved))
    reseal(tmp_path / "run")  # as the cfpred of before the setting wrote it
    assert train_policy(_config(tiny_gvf_dir, steps=100), tmp_path / "run", resume=True, progress=False)["steps"] == 100


def test_a_diverged_agent_stops_the_run_with_a_clear_error_and_keeps_its_checkpoint(tmp_path: Path) -> None:
    from cfpred.gvf.learner import TrainingDivergedError

    # A learning rate of 1e12 drives the networks to NaN within the first updates.
    config = _config(None, state="true_pose", reward="oracle", learning_starts=50, learning_rate=1e12)
    with pytest.raises(TrainingDivergedError, match="action at step 51 is not finite"):
        train_policy(config, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "summary.json").exists() and not (tmp_path / "run" / "policy.msgpack").exists()
