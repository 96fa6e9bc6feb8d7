"""Monte-Carlo evaluation against demon rollouts in the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.data import load_dataset
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.gvf import GVFQuestions, PreviousActionGaussianDemon
from cfpred.gvf.evaluation import choose_states, monte_carlo_targets


def test_one_step_returns_are_the_next_cumulant_for_every_gamma(tiny_dataset_dir: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    questions = GVFQuestions(demon=PreviousActionGaussianDemon(std=1e-9))  # effectively "repeat a_{t-1}"
    rows = np.array([3, 10])
    targets = monte_carlo_targets(dataset, questions, rows, rollouts=3, horizon=1, seed=0, progress=False)
    for g in range(1, 4):
        np.testing.assert_allclose(targets.returns[:, g], targets.returns[:, 0])
    np.testing.assert_allclose(targets.standard_errors, 0.0, atol=1e-6)
    # The same step replayed by hand: restore the state, repeat the previous action, read the cumulant.
    env = PegInHoleEnv(**{**dataset.env_kwargs, "observe_image": False})
    env.reset(seed=0)
    for i, row in enumerate(rows):
        observation, _ = env.set_state(dataset.infos["sim_state"][row])
        _, _, _, _, info = env.step(observation["prev_action"])
        np.testing.assert_allclose(targets.returns[i, 0], info["relative_pose"], atol=1e-6)
    env.close()


def test_longer_horizons_discount_more(tiny_dataset_dir: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    targets = monte_carlo_targets(
        dataset, GVFQuestions(), np.array([2]), rollouts=2, horizon=20, seed=0, progress=False
    )
    magnitude = np.abs(targets.returns[0]).sum(-1)
    assert magnitude[3] > magnitude[2] > magnitude[1] > magnitude[0]  # gamma 0.95 sums the most


def test_states_come_from_held_out_episodes_only(tiny_dataset_dir: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    rows = choose_states(dataset, np.array([2]), count=10, seed=0)
    episode_of_row = {row: ep for row, ep in zip(dataset.obs_index, dataset.episode_index)}
    assert {episode_of_row[row] for row in rows} == {2}
    with pytest.raises(ValueError, match="held-out"):
        choose_states(dataset, np.array([], dtype=int), count=10, seed=0)


def test_cli_trains_and_evaluates_side_by_side(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    for correction in ("ir", "none"):
        result = runner.invoke(
            cli,
            [
                "train-gvf",
                "--dataset",
                str(tiny_dataset_dir),
                "--out",
                str(tmp_path / correction),
                "--steps",
                "12",
                "--batch-size",
                "8",
                "--correction",
                correction,
            ],
        )
        assert result.exit_code == 0, result.output
    result = runner.invoke(
        cli,
        [
            "eval-gvf",
            "--model",
            str(tmp_path / "ir"),
            "--compare",
            str(tmp_path / "none"),
            "--dataset",
            str(tiny_dataset_dir),
            "--states",
            "3",
            "--rollouts",
            "2",
            "--horizon",
            "5",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.output.strip().splitlines()[-1])
    assert [m["correction"] for m in report["models"]] == ["ir", "none"]
    assert [r["gamma"] for r in report["models"][0]["per_gamma"]] == [0.0, 0.5, 0.9, 0.95]
    assert all(np.isfinite(r["r2"]) for m in report["models"] for r in m["per_gamma"])
    for per_gamma in report["models"][0]["per_gamma"]:  # the average is the mean of the six components
        assert len(per_gamma["r2_per_component"]) == 6
        assert per_gamma["r2"] == pytest.approx(np.mean(per_gamma["r2_per_component"]))
    assert "R^2 x" in result.output and "R^2 rz" in result.output


def test_cli_reports_a_bad_dataset_clearly(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["train-gvf", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "m")])
    assert result.exit_code == 2
    assert "does not exist" in result.output


def test_cli_scores_a_gvf_on_the_states_a_policy_visits(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.train import train_policy

    config = PolicyTrainConfig(
        gvf=str(tiny_gvf_dir), steps=200, learning_starts=100, batch_size=32, eval_interval=200, eval_episodes=1
    )
    train_policy(config, tmp_path / "run", progress=False)
    arguments = ["eval-gvf", "--model", str(tiny_gvf_dir), "--states", "4", "--rollouts", "2", "--horizon", "5"]
    result = CliRunner().invoke(cli, [*arguments, "--on-policy", str(tmp_path / "run"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output.strip().splitlines()[-1])
    assert report["states"] == 4 and report["state_source"] == f"policy of {tmp_path / 'run'}"
    assert "4 policy states" in result.output
    assert all(len(r["r2_per_component"]) == 6 for r in report["models"][0]["per_gamma"])
    neither = CliRunner().invoke(cli, arguments)
    assert neither.exit_code == 2 and "exactly one of --dataset" in neither.output


def test_a_model_is_not_scored_on_a_dataset_it_was_not_trained_on(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    from cfpred.data import CollectionConfig, collect

    other = collect(tmp_path / "other", CollectionConfig(runs=4, seed=7, max_steps=10), progress=False)
    result = CliRunner().invoke(cli, ["eval-gvf", "--model", str(tiny_gvf_dir), "--dataset", str(other)])
    assert result.exit_code == 2 and "was trained on another dataset" in result.output


def test_models_of_different_datasets_compare_on_a_test_collection_none_trained_on(
    tiny_dataset_dir: Path, tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    from cfpred.data import CollectionConfig, collect

    other = collect(tmp_path / "other", CollectionConfig(runs=5, seed=7, max_steps=10), progress=False)
    trained = CliRunner().invoke(
        cli, ["train-gvf", "--dataset", str(other), "--out", str(tmp_path / "gvf"), "--steps", "4", "--batch-size", "8"]
    )
    assert trained.exit_code == 0, trained.output
    models = ["eval-gvf", "--model", str(tiny_gvf_dir), "--compare", str(tmp_path / "gvf")]
    sizes = ["--states", "6", "--rollouts", "2", "--horizon", "5"]
    held_out = CliRunner().invoke(cli, [*models, *sizes, "--dataset", str(tiny_dataset_dir)])
    assert held_out.exit_code == 2 and "holds out other episodes" in held_out.output  # another dataset's model

    test = collect(tmp_path / "test", CollectionConfig(runs=3, seed=50, max_steps=10), progress=False)
    result = CliRunner().invoke(cli, [*models, *sizes, "--test-dataset", str(test), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output.strip().splitlines()[-1])
    assert report["states"] == 6 and len(report["models"]) == 2 and "6 test states" in result.output
    own = CliRunner().invoke(cli, [*models, *sizes, "--test-dataset", str(tiny_dataset_dir)])
    assert own.exit_code == 2 and "was trained on this dataset" in own.output
    both = CliRunner().invoke(cli, [*models, "--test-dataset", str(test), "--dataset", str(tiny_dataset_dir)])
    assert both.exit_code == 2 and "exactly one of --dataset" in both.output


def test_gvf_training_resumes_under_another_spelling_of_its_dataset(
    tiny_dataset_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    arguments = ["train-gvf", "--out", str(tmp_path / "gvf"), "--steps", "4", "--batch-size", "8"]
    first = CliRunner().invoke(cli, [*arguments, "--dataset", str(tiny_dataset_dir), "--checkpoint-interval", "2"])
    assert first.exit_code == 0, first.output
    (tmp_path / "gvf" / "model.pt").unlink()  # as if killed after its last checkpoint
    monkeypatch.chdir(tiny_dataset_dir.parent)
    again = CliRunner().invoke(cli, [*arguments, "--dataset", tiny_dataset_dir.name, "--checkpoint-interval", "2"])
    assert again.exit_code == 0, again.output
