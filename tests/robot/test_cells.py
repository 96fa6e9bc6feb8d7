"""Robot cells by name: the simulated workcell, and the Franka with its camera and operator, built and trained
on through the same code path, with a stand-in for ``franky`` and for the camera at those boundaries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cfpred.robot import cells, franka
from cfpred.robot.cells import NOMINAL_GRASP, FrankaCell, open_camera, open_cell
from cfpred.robot.franka import FrankaPanda
from cfpred.robot.simulated import TorqueNoise
from cfpred.robot.target import TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell
from tests.robot.classifiers import constant_classifier
from tests.robot.franky_standin import standin_franky

HOST = "172.16.0.2"


class _BlankCamera:
    """A camera stand-in: grey frames of the policy's size, unstamped."""

    frame_time = None

    def __init__(self, size: int) -> None:
        self.size, self.closed = size, False

    def frame(self) -> np.ndarray:
        return np.full((self.size, self.size, 3), 128, dtype=np.uint8)

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def franka_boundaries(monkeypatch: pytest.MonkeyPatch) -> None:
    """``franky`` and the wrist camera replaced by stand-ins; everything between is cfpred's code."""
    monkeypatch.setattr(franka, "import_franky", standin_franky)
    monkeypatch.setattr(cells, "open_camera", lambda spec, size, driver: _BlankCamera(size))


def test_a_franka_cell_asks_the_operator_for_each_grasp_and_counts_robot_time(franka_boundaries: None) -> None:
    asked: list[str] = []
    cell = open_cell("franka", host=HOST)
    assert isinstance(cell, FrankaCell) and isinstance(cell.driver, FrankaPanda)
    cell = FrankaCell(cell.driver, cell.camera, ask=asked.append)
    cell.nominal_grasp()
    assert asked == []  # already in the taught grasp
    grasp = cell.regrasp(np.random.default_rng(0))
    again = FrankaCell(cell.driver, cell.camera, ask=lambda _: None).regrasp(np.random.default_rng(0))
    assert grasp == again != NOMINAL_GRASP  # drawn from the generator: seeded on a real arm too
    assert "mm along its axis" in asked[-1] and f"{1000 * grasp.offset:+.1f}" in asked[-1]
    cell.nominal_grasp()
    assert asked[-1] == "put the peg back in the taught grasp" and cell.grasp == NOMINAL_GRASP
    cell.move_slot(np.array([0.01, -0.002]))
    assert asked[-1].startswith("move the slot +10.0 mm along the robot's x axis and -2.0 mm along its y axis")
    count = len(asked)
    cell.move_slot(np.array([0.01, -0.002, 0.0]))  # already there: nobody is asked
    cell.move_slot(np.zeros(3))
    assert len(asked) == count + 1 and asked[-1] == "put the slot back where the target was taught"
    before = cell.driver.elapsed
    cell.driver.command_joint_velocities(np.zeros(7))
    assert cell.driver.elapsed - before == pytest.approx(1 / 30, abs=0.02)
    cell.close()
    assert cell.camera.closed


def test_bad_cells_are_refused_before_any_hardware_is_touched() -> None:
    with pytest.raises(ValueError, match="unknown robot"):
        open_cell("ur5")
    with pytest.raises(ValueError, match="--host"):
        open_cell("franka")
    with pytest.raises(ValueError, match="simulated workcell only"):
        open_cell("franka", host=HOST, torque_noise=TorqueNoise(std=0.5))
    with pytest.raises(ValueError, match="unknown camera"):
        open_camera("webcam", 84, None)
    with pytest.raises(ValueError, match="opencv:INDEX"):
        open_camera("opencv:front", 84, None)


def test_train_policy_and_the_scenarios_run_on_the_franka_through_the_real_robot_env(
    franka_boundaries: None, tiny_gvf_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.train import train_policy

    workcell = SimulatedWorkcell(seed=0)
    taught = workcell.teach()
    workcell.close()
    target = tmp_path / "target.json"
    TaughtTarget(taught.pose, taught.joints, robot="franka").save(target)
    for index, name in enumerate(("first", "second")):
        constant_classifier(tmp_path / "classifiers" / name, bias=-5.0, seed=index)
    values = {
        "gvf": str(tiny_gvf_dir),
        "robot": "franka",
        "target": str(target),
        "success_classifiers": str(tmp_path / "classifiers"),
        "steps": 40,
        "learning_starts": 20,
        "batch_size": 16,
        "eval_interval": 40,
        "eval_episodes": 1,
        "buffer_size": 100,
        "grasp_schedule": 0.84,  # the taught grasp throughout (the stand-in never succeeds): no operator needed
    }
    with pytest.raises(ValueError, match="FCI address"):
        PolicyTrainConfig(**values)
    with pytest.raises(ValueError, match="simulated workcell only"):
        PolicyTrainConfig(**values, robot_host=HOST, torque_noise_std=0.3)
    with pytest.raises(ValueError, match="--robot franka"):
        PolicyTrainConfig(**{**values, "robot": "simulated"}, robot_host=HOST)
    summary = train_policy(PolicyTrainConfig(**values, robot_host=HOST), tmp_path / "run", progress=False)
    assert summary["steps"] == 40 and summary["robot_hours"] > 0
    # Fig. 7's tests on the Franka: the arm holds at the perturbation step while the operator moves things.
    from cfpred.experiments.scenarios import SLOT_SHIFT, Scenario, play_scenario
    from cfpred.rl.train import load_finished_run

    prompts: list[str] = []
    monkeypatch.setattr("builtins.input", lambda prompt: prompts.append(prompt) or "")
    _, env, agent = load_finished_run(tmp_path / "run")
    played = play_scenario(env, agent, Scenario("slot_moved", slot_shift=SLOT_SHIFT), 1, seed=0, trace=True)
    assert played.inserted == [None]  # a real arm has no ground truth
    traces = played.traces
    assert prompts[0].startswith("move the slot") and prompts[1].startswith("put the slot back")
    hole = traces[0]["hole"]
    assert np.linalg.norm(hole[-1] - hole[0]) == pytest.approx(SLOT_SHIFT)  # the taught entrance, moved
    play_scenario(env, agent, Scenario("peg_moved", random_grasp=True, move_peg=True), 1, seed=0)
    assert sum("re-grasp the peg" in prompt for prompt in prompts) == 2  # the trial's grasp, then mid-episode
    assert prompts[-1].startswith("put the peg back in the taught grasp")
    env.close()


def test_the_franka_cells_review_asks_the_operator_and_reads_yes_no_or_asks_again(
    franka_boundaries: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    questions: list[str] = []
    driver = open_cell("franka", host=HOST).driver
    cell = FrankaCell(driver, _BlankCamera(84), ask_yes_no=lambda q: questions.append(q) or False)
    assert cell.review_success(np.zeros((84, 84, 3), np.uint8)) is False
    assert questions == ["the success classifiers call this a success: is the peg inserted?"]
    answers = iter(["maybe", "N"])
    monkeypatch.setattr("builtins.input", lambda prompt: next(answers))
    assert cells.ask_operator_yes_no("inserted?") is False  # "maybe" asked again
    monkeypatch.setattr("builtins.input", lambda prompt: "")
    assert cells.ask_operator_yes_no("inserted?") is True  # Enter is yes
    workcell = SimulatedWorkcell(seed=0)
    assert workcell.review_success(np.zeros((84, 84, 3), np.uint8)) is workcell.is_success() is False
    workcell.close()
    cell.close()
