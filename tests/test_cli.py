"""The ``cfpred`` command line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import imageio.v2 as imageio
import pytest
from click.testing import CliRunner

from cfpred.cli import cli


def test_rollout_json_last_line_has_the_results(tmp_path: Path) -> None:
    video = tmp_path / "pbvs.gif"
    result = CliRunner().invoke(
        cli, ["rollout", "--controller", "pbvs", "--episodes", "2", "--seed", "0", "--video", str(video), "--json"]
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["episodes"] == 2
    assert 0.0 <= summary["success_rate"] <= 1.0
    assert 1 <= summary["mean_steps"] <= 100
    frames = imageio.mimread(video)
    assert len(frames) > 2 and frames[0].shape[1] > frames[0].shape[0]  # two views side by side


def test_rollout_random_controller() -> None:
    result = CliRunner().invoke(cli, ["rollout", "--controller", "random", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output.strip().splitlines()[-1])["success_rate"] == 0.0


def test_unknown_controller_is_refused_with_the_choices() -> None:
    result = CliRunner().invoke(cli, ["rollout", "--controller", "teleop"])
    assert result.exit_code == 2
    assert "pbvs" in result.output and "random" in result.output


def test_bad_video_suffix_is_refused(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["rollout", "--episodes", "1", "--video", str(tmp_path / "x.avi")])
    assert result.exit_code == 2
    assert ".gif" in result.output
    assert not (tmp_path / "x.avi").exists()


def test_collect_and_train_gvf_take_their_defaults_from_their_configs() -> None:
    """The configs are the one place a default is written; the command line reads them, without torch."""
    import subprocess
    import sys

    from cfpred.cli import collect, train_gvf_command
    from cfpred.data import CollectionConfig
    from cfpred.gvf import GVFTrainConfig

    collection, gvf = CollectionConfig(), GVFTrainConfig()
    options = {param.name: param.default for param in collect.params}
    for name in ("runs", "pbvs_fraction", "handover_fraction", "seed", "image_size"):
        assert options[name] == getattr(collection, name), name
    options = {param.name: param.default for param in train_gvf_command.params}
    for name in ("steps", "correction", "batch_size", "checkpoint_interval", "seed"):
        assert options[name] == getattr(gvf, name), name
    light = "import sys, cfpred.cli; print('torch' in sys.modules, 'minari' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", light], capture_output=True, text=True, check=True).stdout.split() == [
        "False",
        "False",
    ]


def test_rollout_runs_every_controller_of_the_collection() -> None:
    result = CliRunner().invoke(cli, ["rollout", "--controller", "pbvs_then_random", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output.strip().splitlines()[-1])["episodes"] == 1


RESULTS = Path(__file__).parents[1] / "results"


def test_experiment_tables_are_built_from_the_committed_results(tmp_path: Path) -> None:
    sweep = CliRunner().invoke(
        cli, ["experiment", "sweep-table", str(RESULTS / "online_sweep"), "--plot", str(tmp_path / "sweep.png")]
    )
    assert sweep.exit_code == 0, sweep.output
    assert "| crossq_utd2_prior |    0 |         20207 |" in sweep.output and (tmp_path / "sweep.png").is_file()
    windows = CliRunner().invoke(
        cli, ["experiment", "success-windows", str(RESULTS / "paper_profile" / "paper" / "seed_0"), "--window", "50000"]
    )
    assert windows.exit_code == 0, windows.output
    assert "seed_0" in windows.output
    shutil.copytree(RESULTS / "fig4", tmp_path / "fig4")  # the report redraws the plots where the runs are
    report = ["experiment", "fig4-report", "--panel", "all", "--results", str(tmp_path / "fig4")]
    panels = CliRunner().invoke(cli, report)
    assert panels.exit_code == 0, panels.output
    assert "A: psi beats classifier: agrees" in panels.output and (tmp_path / "fig4" / "panels.png").is_file()


def test_experiment_commands_refuse_what_is_not_there(tmp_path: Path) -> None:
    missing = CliRunner().invoke(cli, ["experiment", "sweep-table", str(tmp_path / "nowhere")])
    assert missing.exit_code == 2 and "does not exist" in missing.output
    empty = CliRunner().invoke(cli, ["experiment", "sweep-table", str(tmp_path)])
    assert empty.exit_code == 2


def test_collect_refuses_runs_beside_a_transition_budget(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        cli, ["collect", "--out", str(tmp_path / "ds"), "--runs", "4", "--transitions-per-controller", "100"]
    )
    assert result.exit_code == 2 and "not both" in result.output and not (tmp_path / "ds").exists()


def test_json_lines_are_strict_json() -> None:
    from cfpred.tables import json_line

    line = json_line({"rate": float("nan"), "rows": [1.0, float("inf")], "name": "x"})
    assert json.loads(line) == {"rate": None, "rows": [1.0, None], "name": "x"} and "NaN" not in line


def test_an_output_under_a_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    import subprocess
    import sys

    (tmp_path / "file").write_text("")
    command = [sys.executable, "-m", "cfpred", "collect", "--out", str(tmp_path / "file" / "ds"), "--runs", "1"]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("Error:") and "file" in result.stderr


def test_a_fixed_slot_dataset_makes_fixed_slot_policy_runs(tmp_path: Path) -> None:
    """The paper's real-world training on the simulator: collect and train with the slot held still."""
    from cfpred.data import load_dataset
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.wrappers import make_online_env

    out = tmp_path / "ds"
    result = CliRunner().invoke(cli, ["collect", "--out", str(out), "--runs", "2", "--fixed-slot"])
    assert result.exit_code == 0, result.output
    assert load_dataset(out).env_kwargs["randomize_slot"] is False
    config = PolicyTrainConfig(state="true_pose", reward="oracle", env_kwargs={"randomize_slot": False})
    env = make_online_env(config, None).unwrapped
    positions = set()
    for seed in range(3):
        env.reset(seed=seed)
        positions.add(tuple(env.layout.slot_position))
    assert len(positions) == 1


def test_the_log_level_follows_verbose_and_quiet(capsys: pytest.CaptureFixture[str]) -> None:
    import logging

    from cfpred.cli import configure_logging
    from cfpred.progress import Progress

    log = logging.getLogger("cfpred.experiments.test")
    for level, shown in ((logging.INFO, True), (logging.WARNING, False)):
        configure_logging(level)
        progress = Progress(log, 2, "trials")
        progress.step("first trial")
        progress.step("second trial")
        err = capsys.readouterr().err
        assert ("first trial (1 of 2 trials; about" in err) is shown and (
            "second trial (2 of 2 trials)\n" in err
        ) is shown
    configure_logging(logging.INFO)
    assert CliRunner().invoke(cli, ["-v", "-q", "--help"]).exit_code == 0  # --help ends before the callback
    result = CliRunner().invoke(cli, ["-v", "-q", "verify", "."])
    assert result.exit_code == 2 and "at most one of -v/--verbose and -q/--quiet" in result.output


def test_an_option_of_a_config_field_says_what_its_docstring_says() -> None:
    from cfpred.cli.options import field_help
    from cfpred.data.config import CollectionConfig
    from cfpred.rl.config import PolicyTrainConfig

    # the first sentence, Sphinx markup read as plain text
    assert field_help(PolicyTrainConfig, "lam") == "lambda of the auxiliary reward exp(-lambda ||psi||)."
    assert field_help(CollectionConfig, "seed").startswith("Master seed: episode i resets the env with seed + i")
    assert "STATES" in field_help(PolicyTrainConfig, "state") and ":data:" not in field_help(PolicyTrainConfig, "state")
    with pytest.raises(KeyError, match="does not explain 'colour'"):
        field_help(PolicyTrainConfig, "colour")


def test_a_list_option_says_what_it_takes(tmp_path: Path) -> None:
    base = ["train-policy", "--state", "true_pose", "--reward", "oracle", "--out", str(tmp_path / "run")]
    for option, value, message in (
        ("--hidden", "64,x", "comma-separated layer sizes"),
        ("--psi-gammas", "0,half", "comma-separated discounts"),
        ("--torque-thresholds", "40,40", "7 positive Nm values"),
    ):
        result = CliRunner().invoke(cli, [*base, option, value])
        assert result.exit_code == 2 and message in result.output, (option, result.output)
    assert not (tmp_path / "run").exists()
