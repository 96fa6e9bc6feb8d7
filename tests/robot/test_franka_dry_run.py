"""The real-robot workflow as a dry run on franky-sim with the Franka driver (docs/real_robot.md, "Before the
first run on an arm"): teach at given joints, collect, train the GVF (and the classifier pair, on the
workcell), train the policy on the arm, and the Fig. 7 table, with the operator's prompts answered by the
test. The wrist camera is cfpred's workcell rendered at franky-sim's joints (``--camera workcell``)."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner, Result

from cfpred.cli import cli
from cfpred.robot.franka import REALTIME_VARIABLE
from cfpred.robot.franky_sim import FrankySim, running_server
from cfpred.robot.workcell import SimulatedWorkcell

pytest.importorskip("franky")

# franky-sim reports its motor torques as tau_ext (its base_simulator: tau_ext_hat_filtered = the applied
# torque), up to 20 Nm in free motion at the collection's speeds: the dry run stops at 3 times libfranka's
# example thresholds, above that and below Franka's torque limits.
DRY_RUN_THRESHOLDS = "60,60,54,54,48,42,36"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FrankySim]:
    with running_server(tmp_path_factory.mktemp("franky-sim")) as running:
        yield running


def _run(*args: str, answers: int = 0) -> Result:
    result = CliRunner().invoke(cli, list(args), input="\n" * answers, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result


def test_teach_collect_train_and_evaluate_on_franky_sim(
    server: FrankySim, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(REALTIME_VARIABLE, "ignore")
    monkeypatch.chdir(tmp_path)
    workcell = SimulatedWorkcell()
    teaching_pose = workcell.guide_to_target().joints  # where the workcell's hole entrance is
    workcell.close()
    arm = ("--robot", "franka", "--host", server.host)
    camera = ("--camera", "workcell", "--torque-thresholds", DRY_RUN_THRESHOLDS)

    joints = ",".join(f"{q:.6f}" for q in teaching_pose)
    taught = _run("robot", "teach", *arm, f"--joints={joints}", "--out", "target.json")
    assert "on the franka robot" in taught.output
    np.testing.assert_allclose(json.loads(Path("target.json").read_text())["joints"], teaching_pose, atol=0.02)

    collected = _run("robot", "collect", *arm, *camera, "--target", "target.json", "--out", "data", "--runs", "4")
    assert "pbvs: 2 episodes" in collected.output and "random: 2 episodes" in collected.output
    _run("train-gvf", "--dataset", "data", "--out", "gvf", "--steps", "20")

    # The pair learns on the workcell, whose scene the mirrored camera renders: on franky-sim PBVS can stall at
    # the hole's entrance (its seventh joint lags), so 4 runs there may hold no success to learn from. At the
    # example torque thresholds the workcell stops most PBVS runs short of the labels' 25 mm: 10 runs hold 2.
    _run("robot", "teach", "--out", "workcell_target.json")
    _run("robot", "collect", "--target", "workcell_target.json", "--out", "workcell_data", "--runs", "10")
    _run("train-success-classifier", "--dataset", "workcell_data", "--out", "cls", "--steps", "20")
    training = (
        *("train-policy", "--gvf", "gvf", *arm, *camera, "--target", "target.json", "--success-classifiers", "cls"),
        *("--steps", "200", "--learning-starts", "100", "--grasp-schedule", "0.84", "--out", "run"),
    )
    _run(*training)
    with open("run/episodes.csv") as file:
        episodes = list(csv.DictReader(file))
    assert int(episodes[-1]["step"]) == 200 and all(float(row["robot_seconds"]) > 0 for row in episodes)
    # The mirrored camera renders at a reading taken after the env's: no image is older than its state.
    assert all(float(row["frame_age_ms"]) <= 0 for row in episodes)

    scenarios = _run("evaluate-scenarios", "--run", "run", "--trials", "1", "--sweep", "0", answers=20)
    for scenario in ("nominal", "random_grasp", "peg_moved", "slot_moved", "slot_0"):
        assert f"| {scenario} " in scenarios.output
    assert "Traceback" not in scenarios.output
