"""``train-policy --robot simulated``: online RL on the real robot's env on the simulated workcell, with the
taught target, the classifier pair, the grasp schedule and torque noise; exact resume without noise."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.gvf import load as load_gvf
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.train import train_policy
from cfpred.rl.wrappers import make_online_env
from cfpred.robot.driver import CameraFault
from cfpred.robot.safety import SafetyLimits
from cfpred.robot.simulated import SimulatedCamera
from tests.configs import small_run
from tests.rl.interrupt import interrupt_training_at
from tests.robot.classifiers import constant_classifier, taught_target_and_pair


@pytest.fixture(scope="module")
def robot_inputs(tmp_path_factory) -> tuple[Path, Path]:
    """A taught target on the simulated workcell, and a pair of classifiers that never see success."""
    return taught_target_and_pair(tmp_path_factory.mktemp("robot"), bias=-5.0)


def _config(gvf: Path, target: Path, classifiers: Path, **overrides) -> PolicyTrainConfig:
    values = {
        "gvf": str(gvf),
        "robot": "simulated",
        "target": str(target),
        "success_classifiers": str(classifiers),
        "steps": 300,
        "eval_interval": 300,
        "grasp_schedule": 0.84,
    }
    return small_run(**{**values, **overrides})


def test_a_robot_run_trains_and_resumes_bit_for_bit(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    config = _config(tiny_gvf_dir, *robot_inputs)
    whole = train_policy(config, tmp_path / "whole", progress=False)
    assert whole["steps"] == 300 and whole["grasp_switch_step"] is None
    with open(tmp_path / "whole" / "episodes.csv") as file:
        assert {row["grasp_randomized"] for row in csv.DictReader(file)} == {"False"}
    assert json.loads((tmp_path / "whole" / "config.json").read_text())["config"]["robot"] == "simulated"
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 250)
        with pytest.raises(KeyboardInterrupt):
            train_policy(config, tmp_path / "run", progress=False)
    resumed = train_policy(config, tmp_path / "run", resume=True, progress=False)
    # Robot time is what the arm spent: the resumed run's first reset moves from another pose, so it differs.
    timeless = {"wall_seconds": 0, "robot_hours": 0}
    assert {**resumed, **timeless} == {**whole, **timeless}
    assert (tmp_path / "run" / "policy.msgpack").read_bytes() == (tmp_path / "whole" / "policy.msgpack").read_bytes()


def test_a_camera_that_stalls_mid_run_is_a_camera_fault_and_the_run_resumes_bit_for_bit(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    config = _config(tiny_gvf_dir, *robot_inputs)
    whole = train_policy(config, tmp_path / "whole", progress=False)
    frame, calls = SimulatedCamera.frame, []

    def stalling_frame(self):  # from its 250th frame on, every frame stamped as a second old
        image = frame(self)
        calls.append(None)
        if len(calls) >= 250:
            self.frame_time -= 1.0
        return image

    with monkeypatch.context() as patch:
        patch.setattr(SimulatedCamera, "frame", stalling_frame)
        with pytest.raises(CameraFault, match=r"1000 ms older than the arm's state after 3 reads"):
            train_policy(config, tmp_path / "run", progress=False)
    resumed = train_policy(config, tmp_path / "run", resume=True, progress=False)
    timeless = {"wall_seconds": 0, "robot_hours": 0}
    assert {**resumed, **timeless} == {**whole, **timeless}
    assert (tmp_path / "run" / "policy.msgpack").read_bytes() == (tmp_path / "whole" / "policy.msgpack").read_bytes()


def test_a_robot_run_evaluates_between_its_training_episodes(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    """One robot: an evaluation due mid-episode waits for the episode's end, which it neither cuts short nor
    (on an evaluation episode that the env ended) breaks."""
    summary = train_policy(_config(tiny_gvf_dir, *robot_inputs, eval_interval=30), tmp_path / "run", progress=False)
    with open(tmp_path / "run" / "episodes.csv") as file:
        episodes = list(csv.DictReader(file))
    with open(tmp_path / "run" / "eval.csv") as file:
        evaluations = [int(row["step"]) for row in csv.DictReader(file)]
    ends = {int(row["step"]) for row in episodes}
    assert summary["steps"] == 300 and len(evaluations) >= 3 and set(evaluations) <= ends | {300}
    assert all(int(row["length"]) > 3 for row in episodes)  # none cut short by an evaluation's time limit


def test_a_simulated_robot_run_logs_the_ground_truth_beside_the_pairs_calls(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    """A pair that calls every image success ends each episode at its first step with the peg in the air:
    the run's success rate is 1 and the simulator's insertion rate, logged beside it, is 0."""
    target, _ = robot_inputs
    for index, name in enumerate(("first", "second")):
        constant_classifier(tmp_path / "always" / name, bias=5.0, seed=index)
    config = _config(tiny_gvf_dir, target, tmp_path / "always", steps=40, learning_starts=20, eval_interval=40)
    summary = train_policy(config, tmp_path / "run", progress=False)
    assert summary["final_success_rate_100"] == 1.0 and summary["final_inserted_rate_100"] == 0.0
    with open(tmp_path / "run" / "episodes.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 40 and {(row["success"], row["inserted"]) for row in rows} == {("True", "False")}
    assert {row["ended_by"] for row in rows} == {"success"}
    assert all(float(row["insertion_depth_mm"]) < 0 for row in rows)  # the peg's tip still above the hole


def test_the_robot_env_reports_noisy_torques_and_no_privileged_figures(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path
) -> None:
    config = _config(tiny_gvf_dir, *robot_inputs, torque_noise_std=0.5, torque_bias=1.0)
    env = make_online_env(config, load_gvf(tiny_gvf_dir))
    _, info = env.reset(seed=0)
    assert "insertion_depth" not in info and "psi" in info
    assert env.get_wrapper_attr("workcell").driver.torque_noise.enabled
    assert env.unwrapped.safety.limits.torque_thresholds == SafetyLimits().torque_thresholds
    env.close()
    raised = (50.0, 50.0, 45.0, 45.0, 16.0, 14.0, 12.0)
    env = make_online_env(_config(tiny_gvf_dir, *robot_inputs, torque_thresholds=raised), load_gvf(tiny_gvf_dir))
    assert env.unwrapped.safety.limits.torque_thresholds == raised
    env.close()


def test_privileged_rewards_and_missing_inputs_are_refused(robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path) -> None:
    with pytest.raises(ValueError, match="only the simulator"):
        make_online_env(_config(tiny_gvf_dir, *robot_inputs, reward="oracle"), load_gvf(tiny_gvf_dir))
    with pytest.raises(ValueError, match="--target"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), robot="simulated")
    with pytest.raises(ValueError, match="robot"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), torque_noise_std=1.0)
    with pytest.raises(ValueError, match="success_frames counts the robot's"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), success_frames=3)
    with pytest.raises(ValueError, match="success_frames must be a whole number >= 1"):
        _config(tiny_gvf_dir, *robot_inputs, success_frames=0)
    env = make_online_env(_config(tiny_gvf_dir, *robot_inputs, success_frames=4), load_gvf(tiny_gvf_dir))
    assert env.unwrapped.success_frames == 4
    env.close()
    target, classifiers = robot_inputs
    with pytest.raises(ValueError, match="no taught target"):
        make_online_env(_config(tiny_gvf_dir, target.parent / "missing.json", classifiers), load_gvf(tiny_gvf_dir))


def test_after_the_schedules_rate_the_workcell_regrasps_each_episode(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    from cfpred.rl.train import PolicyTrainer

    trainer = PolicyTrainer(_config(tiny_gvf_dir, *robot_inputs), tmp_path / "run")
    try:
        workcell = trainer.env.get_wrapper_attr("workcell")
        trainer._apply_grasp_schedule()
        assert workcell.layout.grasp_offset == 0.0 and workcell.layout.grasp_tilt == 0.0
        trainer.episodes = [{"step": i, "episode": i, "success": True, "success_rate_100": 0.9} for i in range(1, 101)]
        trainer._apply_grasp_schedule()
        first = workcell.layout
        trainer._apply_grasp_schedule()
        again = workcell.layout  # one grasp per episode index: the same episode, the same grasp
        assert first.grasp_offset != 0.0
        assert (again.grasp_offset, again.grasp_tilt) == (first.grasp_offset, first.grasp_tilt)
    finally:
        trainer.close()


def test_with_a_grasp_width_the_workcells_fingers_grasp_the_peg_at_each_grasp_change(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    from cfpred.rl.train import PolicyTrainer

    trainer = PolicyTrainer(_config(tiny_gvf_dir, *robot_inputs, grasp_width=0.02), tmp_path / "run")
    try:
        workcell = trainer.env.get_wrapper_attr("workcell")
        trainer.episodes = [{"step": i, "episode": i, "success": True, "success_rate_100": 0.9} for i in range(1, 101)]
        trainer._apply_grasp_schedule()
        assert workcell.gripper is not None and workcell.gripper.outcome is not None
        grasp = (workcell.layout.grasp_offset, workcell.layout.grasp_tilt)
        assert grasp != workcell.drawn_grasp and grasp == pytest.approx(workcell.drawn_grasp, abs=0.03)
    finally:
        trainer.close()


def test_slot_shifts_move_the_slot_each_training_episode_and_back_for_evaluations(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path, monkeypatch
) -> None:
    """Each training episode meets the slot displaced within the radius (its own seeded draw, logged), the
    evaluations the taught slot; an interrupted run resumes with the same displacements."""
    from cfpred.robot.workcell import SimulatedWorkcell, centre_layout

    moves: list[np.ndarray] = []
    original = SimulatedWorkcell.move_slot

    def move_slot(cell: SimulatedWorkcell, shift: np.ndarray) -> None:
        moves.append(shift)
        original(cell, shift)

    monkeypatch.setattr(SimulatedWorkcell, "move_slot", move_slot)
    config = _config(tiny_gvf_dir, *robot_inputs, steps=200, eval_interval=100, slot_shift=0.01)
    whole = train_policy(config, tmp_path / "whole", progress=False)
    with open(tmp_path / "whole" / "episodes.csv") as file:
        shifts = [float(row["slot_shift_mm"]) for row in csv.DictReader(file)]
    assert len(shifts) >= 2 and all(0 < shift <= 10 for shift in shifts) and len(set(shifts)) == len(shifts)
    drawn, restored = moves[0::2], moves[1::2]  # each episode's move, then the move back
    assert [round(1000 * float(np.hypot(*shift[:2])), 1) for shift in drawn][: len(shifts)] == shifts
    assert all(not shift.any() for shift in restored)
    with monkeypatch.context() as patch:
        interrupt_training_at(patch, 150)
        with pytest.raises(KeyboardInterrupt):
            train_policy(config, tmp_path / "run", progress=False)
    resumed = train_policy(config, tmp_path / "run", resume=True, progress=False)
    assert {**resumed, "wall_seconds": 0, "robot_hours": 0} == {**whole, "wall_seconds": 0, "robot_hours": 0}

    # The ground truth logged with an episode is read in the slot it met, before the slot is put back.
    judged_at: list[float] = []
    depth = SimulatedWorkcell.insertion_depth

    def insertion_depth(cell: SimulatedWorkcell) -> float:
        judged_at.append(float(np.hypot(*(cell.layout.slot_position - centre_layout().slot_position)[:2])))
        return depth(cell)

    monkeypatch.setattr(SimulatedWorkcell, "insertion_depth", insertion_depth)
    train_policy(config, tmp_path / "judged", progress=False)
    assert [round(1000 * d, 1) for d in judged_at] == shifts
    with pytest.raises(ValueError, match="slot_shift moves the robot cell's slot"):
        PolicyTrainConfig(gvf=str(tiny_gvf_dir), slot_shift=0.01)
    with pytest.raises(ValueError, match=r"slot_shift must be a radius in \[0, 0.05\] m"):
        _config(tiny_gvf_dir, *robot_inputs, slot_shift=1.0)


def test_the_scenarios_move_the_workcells_slot_and_put_it_back(
    robot_inputs: tuple[Path, Path], tiny_gvf_dir: Path, tmp_path: Path
) -> None:
    from cfpred.experiments.scenarios import PERTURB_STEP, SLOT_SHIFT, Scenario, play_scenario
    from cfpred.rl.train import load_finished_run

    train_policy(_config(tiny_gvf_dir, *robot_inputs, steps=200), tmp_path / "run", progress=False)
    _, env, agent = load_finished_run(tmp_path / "run")
    workcell = env.get_wrapper_attr("workcell")
    slot = workcell.layout.slot_position.copy()
    played = play_scenario(env, agent, Scenario("slot_moved", slot_shift=SLOT_SHIFT), 2, seed=0, trace=True)
    assert all(isinstance(inserted, bool) for inserted in played.inserted)  # the workcell's ground truth
    assert all(isinstance(depth, float) for depth in played.depths)
    for success, ending in zip(played.successes, played.endings):
        assert (ending == "success") == success
        assert ending in ("success", "workspace stop", "reflex", "time limit") or ending.startswith("torque stop")
    for trace in played.traces:
        moves = np.linalg.norm(np.diff(trace["hole"], axis=0), axis=1)
        assert moves[PERTURB_STEP - 2] == pytest.approx(SLOT_SHIFT, abs=1e-9)
    np.testing.assert_array_equal(workcell.layout.slot_position, slot)
    play_scenario(env, agent, Scenario("random_grasp", random_grasp=True), 1, seed=0)
    assert workcell.layout.grasp_offset == 0.0  # back at the nominal grasp
    env.close()

    # The same run's policy replayed for where it meets the safety monitor: seeded, so twice the same.
    from cfpred.experiments.policy_stops import replay_stops, stops_table

    rows = replay_stops(tmp_path / "run", episodes=2, sample=False, drawn_grasps=True)
    assert rows == replay_stops(tmp_path / "run", episodes=2, sample=False, drawn_grasps=True)
    for row in rows:
        assert row["ending"] in ("success", "workspace stop", "reflex", "time limit") or "torque" in row["ending"]
        assert 1 <= row["steps"] <= 100 and np.isfinite(row["depth_before_end"]) and row["torque_before_end"] >= 0
    assert "| ending " in stops_table(rows) and "speed arriving at the entrance (mm/s)" in stops_table(rows)
    arrived = [row for row in rows if row["arrival_lateral"] is not None]
    assert all(np.all(np.isfinite(row["arrival_psi_error_xy"])) for row in arrived)
    assert "psi's scatter arriving (mm)" in stops_table(rows) and (not arrived or "mean over" in stops_table(rows))
    result = CliRunner().invoke(cli, ["experiment", "policy-stops", str(tmp_path), "--episodes", "1"])
    assert result.exit_code != 0 and "Traceback" not in result.output  # not a run directory


def test_the_stop_figures_read_the_step_before_the_stop_the_arrival_and_psis_scatter_about_its_bias() -> None:
    from cfpred.experiments.policy_stops import episode_figures, stops_table
    from cfpred.sim.world import CONTROL_DT

    # The peg comes down 10 mm per step from 20 mm above the entrance, 2 mm off the axis, meets 60 Nm at the
    # entrance (psi 0.5 mm off the target there), and the stop lifts it 40 mm (the last reading).
    depths = [-20.0, -10.0, -4.0, -40.0]
    readings = [
        {"depth": d, "lateral": 2.0, "torque": t, "psi_error_xy": p}
        for d, t, p in zip(depths, [0.1, 0.2, 0.3, 0.0], [None, [3.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    ]
    figures = episode_figures(readings, "torque stop, joint 2")
    assert figures["depth_before_end"] == -4.0 and figures["torque_before_end"] == 0.3
    assert figures["arrival_speed"] == pytest.approx(6.0 / CONTROL_DT) and figures["arrival_lateral"] == 2.0
    assert figures["arrival_psi_error_xy"] == [0.5, 0.0]
    assert figures["steps"] == 4 and figures["ending"] == "torque stop, joint 2"
    above = {"depth": -30.0, "lateral": 5.0, "torque": 0.0, "psi_error_xy": [1.0, 0.0]}
    never = episode_figures([above] * 3, "time limit")
    assert never["arrival_speed"] is None and never["arrival_lateral"] is None and never["arrival_psi_error_xy"] is None
    # psi's bias (its mean error) is taken out of each episode's scatter: 3 mm right of the target on one, 1 mm
    # on the other, so 2 mm of bias and 1 mm of scatter each.
    rows = [dict(figures, arrival_psi_error_xy=[x, 0.0]) for x in (3.0, 1.0)]
    table = stops_table(rows)
    assert "2.00, 0.00 mm" in table and table.splitlines()[2].split("|")[-2].strip() == "1"
