"""A tiny SAC run writes the documented run directory and resumes to the same total."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cfpred.rl import train as train_module
from cfpred.rl.train import PolicyTrainConfig, steps_to, train_policy


def _config(gvf: Path, **overrides) -> PolicyTrainConfig:
    values = dict(gvf=str(gvf), steps=400, learning_starts=100, batch_size=32, eval_interval=200, eval_episodes=1,
                  checkpoint_interval=200, buffer_size=1000)
    return PolicyTrainConfig(**{**values, **overrides})


def test_tiny_run_writes_the_documented_run_directory(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    summary = train_policy(_config(tiny_gvf_dir), tmp_path / "run", progress=False)
    run = tmp_path / "run"
    for name in ("config.json", "episodes.csv", "eval.csv", "tensorboard", "checkpoint/model.zip",
                 "checkpoint/replay_buffer.pkl", "checkpoint/state.json", "policy.zip", "summary.json"):
        assert (run / name).exists(), name
    assert summary["steps"] == 400 and summary["episodes"] == 4
    assert set(summary) >= {"final_success_rate_100", "steps", "steps_to_50", "steps_to_80"}
    config = json.loads((run / "config.json").read_text())
    assert config["config"]["seed"] == 0 and config["gvf_model_hash"] and config["observation_size"] == 31
    with open(run / "episodes.csv") as file:
        rows = list(csv.DictReader(file))
    assert [int(r["step"]) for r in rows] == [100, 200, 300, 400]
    assert set(rows[0]) == {"step", "episode", "success", "return", "length", "success_rate_100"}


def test_interrupted_run_resumes_to_the_same_total(tiny_gvf_dir: Path, tmp_path: Path, monkeypatch) -> None:
    run = tmp_path / "run"
    original = train_module._Callback._on_step

    def crash_after_300(self):
        if self.model.num_timesteps == 300:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(train_module._Callback, "_on_step", crash_after_300)
    with pytest.raises(KeyboardInterrupt):
        train_policy(_config(tiny_gvf_dir), run, progress=False)
    assert json.loads((run / "checkpoint" / "state.json").read_text())["steps"] == 200
    monkeypatch.setattr(train_module._Callback, "_on_step", original)
    with pytest.raises(FileExistsError, match="--resume"):
        train_policy(_config(tiny_gvf_dir), run, progress=False)
    summary = train_policy(_config(tiny_gvf_dir), run, resume=True, progress=False)
    assert summary["steps"] == 400
    with pytest.raises(ValueError, match="another configuration"):
        train_policy(_config(tiny_gvf_dir, lam=3.0), run, resume=True, progress=False)


def test_steps_to_threshold_needs_a_full_window() -> None:
    episodes = [{"step": 10 * i, "episode": i, "success_rate_100": 1.0 if i > 100 else 0.4} for i in range(1, 150)]
    assert steps_to(0.5, episodes) == 1010
    assert steps_to(0.3, episodes) == 1000
    assert steps_to(0.5, episodes[:90]) is None


def test_defaults_agree_across_the_cli_the_config_and_the_wrappers() -> None:
    """The CLI hard-codes its defaults (it must not import SB3 to build its help); they must not drift."""
    import inspect

    import click

    from cfpred.cli import train_policy_command
    from cfpred.rl.wrappers import AuxiliaryRewardWrapper, make_counterfactual_env

    defaults = PolicyTrainConfig(gvf="")
    cli = {param.name: param.default for param in train_policy_command.params}
    assert (cli["steps"], cli["lam"], cli["success_reward"], cli["alpha_offset"], cli["action_scale"]) == (
        defaults.steps, defaults.lam, defaults.success_reward, defaults.alpha_offset, defaults.action_scale)
    assert cli["target_entropy"] is defaults.target_entropy is None
    context = click.Context(train_policy_command)
    flags = {param.name: param.get_default(context) for param in train_policy_command.params}
    assert flags["terminal_reward_only"] is (not defaults.auxiliary_reward) is False
    assert inspect.signature(make_counterfactual_env).parameters["auxiliary_reward"].default is True
    assert inspect.signature(AuxiliaryRewardWrapper.__init__).parameters["auxiliary"].default is True
    assert tuple(int(h) for h in cli["hidden"].split(",")) == defaults.hidden_sizes
    for function in (make_counterfactual_env, AuxiliaryRewardWrapper.__init__):
        parameters = inspect.signature(function).parameters
        for name in ("lam", "success_reward", "alpha_offset", "action_scale"):
            if name in parameters:
                assert parameters[name].default == getattr(defaults, name), (function.__qualname__, name)
