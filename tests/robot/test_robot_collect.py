"""``cfpred robot collect``: the offline collection on a robot cell, through the real robot's env, with
kinematic success labels and no simulator state; the GVF and the classifiers learn from such a dataset."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.controllers.factory import make_controller
from cfpred.controllers.settings import ControllerSettings
from cfpred.data import CollectionConfig, DatasetError, collect, load_dataset
from cfpred.data.collection import collect_on_robot
from cfpred.data.dataset import ROBOT_KEY
from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS
from cfpred.robot.success import LABEL_DEPTH, KinematicSuccess
from cfpred.robot.target import GraspGeometry, TargetError, TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell
from cfpred.task import PEG_IN_HOLE_REAL_ID, SUCCESS_DEPTH

CONFIG = CollectionConfig(runs=4, seed=0, max_steps=60, randomize_slot=False)


@pytest.fixture(scope="module")
def robot_dataset(tmp_path_factory) -> tuple[Path, TaughtTarget]:
    """4 runs (2 PBVS, 2 random) collected on the simulated workcell, and the target they used."""
    root = tmp_path_factory.mktemp("robot_data")
    cell = SimulatedWorkcell(seed=0)
    target = cell.teach()
    try:
        collect_on_robot(root / "dataset", CONFIG, cell, target, progress=False)
    finally:
        cell.close()
    return root / "dataset", target


def test_a_robot_dataset_holds_the_real_envs_readings_and_no_simulator_state(
    robot_dataset: tuple[Path, TaughtTarget],
) -> None:
    directory, target = robot_dataset
    dataset = load_dataset(directory)
    assert dataset.num_episodes == 4 and sorted(dataset.episode_controllers) == ["pbvs", "pbvs", "random", "random"]
    assert "sim_state" not in dataset.infos
    assert dataset.metadata["cfpred_env_id"] == PEG_IN_HOLE_REAL_ID
    robot = json.loads(dataset.metadata[ROBOT_KEY])
    assert robot["robot"] == "simulated" and robot["target"] == target.pose.tolist()
    assert robot["safety"]["torque_thresholds"] == list(DEFAULT_TORQUE_THRESHOLDS)
    assert robot["label_depth"] == LABEL_DEPTH
    with pytest.raises(DatasetError, match="collected on a robot"):
        dataset.sim_states("the Monte-Carlo evaluation")
    # Success labels are the episodes' terminations, and every episode ends exactly once.
    ends = np.r_[np.flatnonzero(np.diff(dataset.episode_index)), dataset.num_transitions - 1]
    assert np.all(dataset.terminated[ends] | dataset.truncated[ends])
    np.testing.assert_array_equal(dataset.infos["is_success"][dataset.next_obs_index], dataset.terminated)
    assert np.all(np.isfinite(dataset.infos["relative_pose"]))


def pbvs_steps(
    cell: SimulatedWorkcell, target: TaughtTarget, depth: float, seeds: int
) -> list[tuple[bool, bool, bool]]:
    """Each step of ``seeds`` PBVS episodes on ``cell`` under kinematic labels at ``depth`` below ``target``:
    whether the label called success, whether the simulator has the peg inserted at ``depth``, and at 20 mm."""
    env = PegInHoleRealEnv(cell.driver, cell.camera, target, KinematicSuccess(target, depth=depth))
    steps = []
    for seed in range(seeds):
        controller = make_controller("pbvs", ControllerSettings())
        controller.reset(seed=seed)
        observation, info = env.reset(seed=seed)
        for _ in range(100):
            observation, _, terminated, truncated, info = env.step(controller.act(observation, info)[0])
            steps.append((terminated, cell.is_success(depth), cell.is_success()))
            if terminated or truncated:
                break
    return steps


def test_the_kinematic_label_is_the_simulators_success_at_the_taught_slot_and_grasp() -> None:
    cell = SimulatedWorkcell(seed=0)
    steps = pbvs_steps(cell, cell.teach(), SUCCESS_DEPTH, seeds=6)
    cell.close()
    labels, truths = [label for label, _, _ in steps], [truth for _, truth, _ in steps]
    assert labels == truths and any(labels)  # PBVS inserts in some of them


def test_labels_5_mm_deeper_call_success_only_past_it_and_the_depth_is_part_of_the_datasets_identity(
    tmp_path: Path,
) -> None:
    assert LABEL_DEPTH > SUCCESS_DEPTH
    cell = SimulatedWorkcell(seed=0)
    target = cell.teach()
    steps = pbvs_steps(cell, target, LABEL_DEPTH, seeds=4)
    try:
        assert all(label == truth for label, truth, _ in steps) and any(label for label, _, _ in steps)
        assert any(inserted and not label for label, _, inserted in steps)  # past 20 mm, short of the labels' 25
        config = dataclasses.replace(CONFIG, runs=2)
        collect_on_robot(tmp_path / "task", config, cell, target, progress=False, label_depth=SUCCESS_DEPTH)
        assert "label_depth" not in json.loads(load_dataset(tmp_path / "task").metadata[ROBOT_KEY])  # as before it
        with pytest.raises(FileExistsError):  # the same runs labelled at another depth are another dataset
            collect_on_robot(tmp_path / "task", config, cell, target, progress=False)
    finally:
        cell.close()


def test_rerunning_keeps_the_dataset_and_other_sources_are_refused(
    robot_dataset: tuple[Path, TaughtTarget], tmp_path: Path
) -> None:
    directory, target = robot_dataset
    before = (directory / "data" / "main_data.hdf5").read_bytes()
    cell = SimulatedWorkcell(seed=0)
    try:
        collect_on_robot(directory, CONFIG, cell, target, progress=False)  # the same command's finished work
        with pytest.raises(
            ValueError,
            match="the slot moves by slot_shift, not by the simulator.s draw: collect with randomize_slot=False",
        ):
            collect_on_robot(tmp_path / "other", CollectionConfig(runs=2), cell, target, progress=False)
    finally:
        cell.close()
    assert (directory / "data" / "main_data.hdf5").read_bytes() == before
    with pytest.raises(FileExistsError):
        collect(directory, CONFIG, progress=False)  # the simulator's collection is another dataset


def test_an_interrupted_robot_collection_resumes_only_for_its_own_target(
    robot_dataset: tuple[Path, TaughtTarget], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cfpred.data import collection

    _, target = robot_dataset
    pose = target.pose.copy()
    pose[0, 3] += 0.01
    elsewhere = TaughtTarget(pose, target.joints, target.robot)
    config = dataclasses.replace(CONFIG, runs=2)
    cell = SimulatedWorkcell(seed=0)
    try:
        with monkeypatch.context() as patch:
            patch.setattr(collection, "_assemble", _interrupt)
            with pytest.raises(KeyboardInterrupt):
                collect_on_robot(tmp_path / "data", config, cell, target, progress=False)
        with pytest.raises(ValueError, match="another configuration"):
            collect_on_robot(tmp_path / "data", config, cell, elsewhere, progress=False)
        collect_on_robot(tmp_path / "data", config, cell, target, progress=False)
    finally:
        cell.close()
    assert load_dataset(tmp_path / "data").num_episodes == 2


def _interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def test_the_gvf_the_classifier_pair_and_a_robot_run_learn_from_a_robot_dataset(
    robot_dataset: tuple[Path, TaughtTarget], tmp_path: Path
) -> None:
    from cfpred.gvf import GVFTrainConfig, train_gvf
    from cfpred.representations.success_classifiers import figures_table, train_success_classifiers

    dataset = load_dataset(robot_dataset[0])
    config = GVFTrainConfig(steps=10, batch_size=16, discriminator_warmup_steps=5, rho_refresh_interval=5)
    train_gvf(dataset, tmp_path / "gvf", config, progress=False)
    assert (tmp_path / "gvf" / "model.pt").is_file()
    figures = train_success_classifiers(dataset, tmp_path / "pair", steps=5, progress=False)
    assert "pair_false_positives_by_depth" not in figures  # no simulator state to replay the depth from
    assert "insertion depth" not in figures_table(figures)
    # The real workflow's last stage: online RL on the robot's env, its replay buffer prefilled with the robot's
    # own offline runs (no simulator state needed).
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.train import train_policy

    directory, target = robot_dataset
    target.save(tmp_path / "target.json")
    config = PolicyTrainConfig(
        gvf=str(tmp_path / "gvf"),
        robot="simulated",
        target=str(tmp_path / "target.json"),
        success_classifiers=str(tmp_path / "pair"),
        prior_data=str(directory),
        steps=60,
        learning_starts=30,
        batch_size=16,
        eval_interval=60,
        eval_episodes=1,
        buffer_size=1000,
        grasp_schedule=0.84,
    )
    assert train_policy(config, tmp_path / "run", progress=False)["steps"] == 60
    # How far that GVF's psi follows a moved slot, measured at its target, saved and tabled by the command.
    results = tmp_path / "following"
    measured = CliRunner().invoke(
        cli, ["experiment", "slot-following", "--run", str(tmp_path), "--episodes", "1", "--results", str(results)]
    )
    assert measured.exit_code == 0, measured.output
    figures = json.loads((results / f"{tmp_path.name}.json").read_text())
    assert figures["gvf_reads_joints"] and figures["probes"] % 2 == 0 and figures["probes"] > 0  # x, then y
    low, high = figures["quartiles"]
    assert np.isfinite(figures["median"]) and low <= figures["median"] <= high
    assert re.search(rf"\| {tmp_path.name} +\| +yes +\| +10 +\| +{figures['probes']} ", measured.output)
    empty = CliRunner().invoke(cli, ["experiment", "slot-following", "--results", str(tmp_path / "none")])
    assert empty.exit_code != 0 and "no figures in" in empty.output
    no_gvf = CliRunner().invoke(cli, ["experiment", "slot-following", "--run", str(results), "--results", str(results)])
    assert no_gvf.exit_code != 0 and f"--run {results}: " in no_gvf.output and "Traceback" not in no_gvf.output


def _taught_and_collect_args(tmp_path: Path) -> tuple[Path, list[str]]:
    """A target taught on the simulated workcell (``robot teach``), and ``robot collect``'s arguments for 2
    PBVS runs at it, ``--out`` last, for the dataset's directory."""
    target = tmp_path / "target.json"
    assert CliRunner().invoke(cli, ["robot", "teach", "--out", str(target)]).exit_code == 0
    return target, ["robot", "collect", "--target", str(target), "--runs", "2", "--pbvs-fraction", "1", "--out"]


def test_the_command_collects_on_the_simulated_workcell_and_reports_each_controller(tmp_path: Path) -> None:
    runner = CliRunner()
    target, args = _taught_and_collect_args(tmp_path)
    out = tmp_path / "dataset"
    result = runner.invoke(cli, [*args, str(out)])
    assert result.exit_code == 0, result.output
    assert "pbvs: 2 episodes" in result.output and f"dataset written to {out}" in result.output
    franka_target = tmp_path / "franka.json"
    taught = TaughtTarget.load(target)
    TaughtTarget(taught.pose, taught.joints, robot="franka").save(franka_target)
    refused = runner.invoke(cli, ["robot", "collect", "--out", str(tmp_path / "x"), "--target", str(franka_target)])
    assert refused.exit_code != 0 and "taught on the franka robot" in refused.output
    with pytest.raises(TargetError, match="not the franka"):
        taught.require_robot("franka")


def test_the_command_collects_at_drawn_grasps_grasped_by_the_workcells_fingers(tmp_path: Path) -> None:
    from cfpred.data.collection import drawn_grasps_of

    runner = CliRunner()
    _, args = _taught_and_collect_args(tmp_path)
    result = runner.invoke(cli, [*args, str(tmp_path / "drawn"), "--drawn-grasps", "--grasp-width", "0.02"])
    assert result.exit_code == 0, result.output
    assert drawn_grasps_of(json.loads(load_dataset(tmp_path / "drawn").metadata[ROBOT_KEY]))
    # Where the fingers hold the peg is the scene's on the simulated workcell; the Franka must be told.
    refused = runner.invoke(cli, [*args, str(tmp_path / "x"), "--grasp-geometry", "0.0", "0.05"])
    assert refused.exit_code != 0 and "the simulated workcell's grasp geometry is its scene's" in refused.output
    franka = ["--robot", "franka", "--host", "127.0.0.1", "--drawn-grasps"]
    refused = runner.invoke(cli, [*args, str(tmp_path / "y"), *franka])
    assert refused.exit_code != 0 and "--drawn-grasps on the Franka needs --grasp-geometry HOLD TIP" in refused.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()  # refused before anything moved
    with pytest.raises(ValueError, match=r"its tip beyond the held point \(tip > 0 m\): got hold 0.0, tip nan"):
        GraspGeometry(0.0, float("nan"))


def test_the_safety_study_counts_how_pbvs_episodes_end_at_each_threshold(tmp_path: Path) -> None:
    out = tmp_path / "study.json"
    result = CliRunner().invoke(
        cli, ["robot", "safety-study", "--scales", "1,3", "--episodes", "2", "--json", str(out)]
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())["rows"]
    assert [row["scale"] for row in rows] == [1.0, 3.0]
    for row in rows:
        assert row["inserted"] + row["torque_stop"] + row["reflex"] + row["time_limit"] == 2
    assert rows[1]["thresholds_nm"] == [3 * t for t in DEFAULT_TORQUE_THRESHOLDS]
    assert "threshold scale" in result.output
    bad = CliRunner().invoke(cli, ["robot", "safety-study", "--scales", "0,1"])
    assert bad.exit_code != 0 and "positive" in bad.output


def test_torque_thresholds_are_checked_where_they_are_given(tmp_path: Path) -> None:
    runner = CliRunner()
    target = tmp_path / "target.json"
    runner.invoke(cli, ["robot", "teach", "--out", str(target)])
    args = ["robot", "collect", "--out", str(tmp_path / "d"), "--target", str(target), "--torque-thresholds", "40,40"]
    result = runner.invoke(cli, args)
    assert result.exit_code != 0 and "7 positive Nm values" in result.output
    no_robot = ["train-policy", "--state", "true_pose", "--reward", "oracle", "--out", str(tmp_path / "p")]
    refused = runner.invoke(cli, [*no_robot, "--torque-thresholds", "1,1,1,1,1,1,1"])
    assert refused.exit_code != 0 and "the robot's (--robot)" in refused.output


def test_the_collection_report_tells_safety_stops_from_budget_cuts(tmp_path: Path, tiny_gvf_dir: Path) -> None:
    runner = CliRunner()
    target = tmp_path / "target.json"
    runner.invoke(cli, ["robot", "teach", "--out", str(target)])
    out = tmp_path / "dataset"
    args = ["robot", "collect", "--out", str(out), "--target", str(target), "--transitions-per-controller", "150"]
    result = runner.invoke(cli, [*args, "--torque-thresholds", "3,3,3,3,3,3,3"])  # PBVS's contacts exceed 3 Nm
    assert result.exit_code == 0, result.output
    dataset = load_dataset(out)
    stopped = dataset.infos["safety_stop"][dataset.next_obs_index]
    assert stopped.any() and np.all(dataset.truncated[stopped])  # a stop ends its episode, truncated
    assert not dataset.infos["robot_fault"].any()
    # The random controller's 150 transitions are one full episode (100 steps) and one the budget cut at 50.
    assert "random: 2 episodes, 0 inserted, 0 stopped by the safety monitor, 0 by a reflex, 1 cut" in result.output
    assert f"pbvs: {dataset.num_episodes - 2} episodes" in result.output
    assert f"inserted, {int(stopped.sum())} stopped by the safety monitor" in result.output.split("pbvs:")[1]

    # A robot run's prior data with a stop penalty: the transitions into those stops are terminal failures.
    from cfpred.gvf import load as load_gvf
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.prior import prior_transitions
    from cfpred.rl.wrappers import make_online_env
    from tests.robot.classifiers import constant_classifier

    for index, name in enumerate(("first", "second")):
        constant_classifier(tmp_path / "pair" / name, bias=-5.0, seed=index)
    robot = {"gvf": str(tiny_gvf_dir), "robot": "simulated", "target": str(target)}
    runs = {
        penalty: PolicyTrainConfig(**robot, success_classifiers=str(tmp_path / "pair"), stop_penalty=penalty)
        for penalty in (None, 7.0)
    }
    kept = np.abs(dataset.actions / runs[None].action_scale).max(axis=1) <= 1.0
    into_stop = stopped[kept]
    assert into_stop.any()  # PBVS at the entrance is slow enough for the policy to express
    read = {}
    for penalty, config in runs.items():
        env = make_online_env(config, load_gvf(tiny_gvf_dir))
        try:
            read[penalty] = prior_transitions(out, env, config)
        finally:
            env.close()
    for plain, penalised, stop in zip(read[None], read[7.0], into_stop, strict=True):
        if stop:
            assert plain.truncated and not plain.terminated and plain.reward != -7.0
            assert penalised.terminated and not penalised.truncated and penalised.reward == -7.0
        else:
            assert (penalised.reward, penalised.terminated, penalised.truncated) == (
                plain.reward,
                plain.terminated,
                plain.truncated,
            )


def test_a_target_moved_for_the_grasp_is_where_the_simulator_puts_that_pegs_target() -> None:
    cell = SimulatedWorkcell(seed=0)
    taught = cell.teach()
    rng = np.random.default_rng(1)
    try:
        teaching_error = np.abs(cell.world.target_transform() - taught.pose).max()  # the IK's, at the taught grasp
        assert teaching_error < 1e-4
        np.testing.assert_allclose(cell.grasp_target(taught).pose, taught.pose)  # the taught grasp: unmoved
        for _ in range(4):
            layout = cell.regrasp(rng)
            assert abs(layout.grasp_offset) > 0 and abs(layout.grasp_tilt) > 0
            moved = cell.grasp_target(taught).pose
            assert np.abs(moved - cell.world.target_transform()).max() < 1e-4  # the teaching error, no more
            assert np.abs(moved - taught.pose).max() > 1e-2  # and it did move (turned, mostly)
    finally:
        cell.close()


def test_at_a_drawn_grasp_labels_and_pbvs_follow_the_moved_target_and_not_the_taught_one() -> None:
    cell = SimulatedWorkcell(seed=0)
    taught = cell.teach()
    rng = np.random.default_rng(3)
    followed, unfollowed = [], []
    try:
        for steps, follow in ((followed, True), (unfollowed, False), (followed, True), (unfollowed, False)):
            cell.regrasp(rng)
            steps += pbvs_steps(cell, cell.grasp_target(taught) if follow else taught, SUCCESS_DEPTH, seeds=2)
    finally:
        cell.close()
    assert all(label == truth for label, truth, _ in followed) and any(label for label, _, _ in followed)
    assert unfollowed and not any(truth for _, truth, _ in unfollowed)  # aimed at the taught target: no insertion


def test_a_collection_at_drawn_grasps_draws_one_per_run_from_its_seed_and_ends_at_the_taught_grasp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cfpred.data.collection import drawn_grasps_of

    cell = SimulatedWorkcell(seed=0)
    target = cell.teach()
    grasps: list[tuple[float, float]] = []
    regrasp = cell.regrasp

    def recorded(rng: np.random.Generator):  # type: ignore[no-untyped-def]
        layout = regrasp(rng)
        grasps.append((layout.grasp_offset, layout.grasp_tilt))
        return layout

    monkeypatch.setattr(cell, "regrasp", recorded)
    config = dataclasses.replace(CONFIG, runs=3)
    try:
        collect_on_robot(tmp_path / "drawn", config, cell, target, progress=False, drawn_grasps=True)
        assert (cell.layout.grasp_offset, cell.layout.grasp_tilt) == (0.0, 0.0)  # the online stage starts there
        first = list(grasps)
        collect_on_robot(tmp_path / "again", config, cell, target, progress=False, drawn_grasps=True)
        with pytest.raises(FileExistsError):  # the same runs at the taught grasp are another dataset
            collect_on_robot(tmp_path / "drawn", config, cell, target, progress=False)
    finally:
        cell.close()
    assert len(first) == 3 and len(set(first)) == 3 and grasps[3:] == first  # one per run, from its seed
    robot = json.loads(load_dataset(tmp_path / "drawn").metadata[ROBOT_KEY])
    assert drawn_grasps_of(robot) and not drawn_grasps_of({"robot": "simulated"})


def test_a_target_moved_with_the_slot_is_where_teaching_there_puts_it() -> None:
    cell = SimulatedWorkcell(seed=0)
    taught = cell.teach()
    try:
        for shift in (np.array([0.01, 0.0]), np.array([-0.007, 0.012, 0.0])):
            cell.move_slot(shift)
            assert np.abs(taught.moved_by(shift).pose - cell.teach().pose).max() < 1e-5  # the IK's error
        cell.move_slot(np.zeros(2))
        np.testing.assert_allclose(cell.teach().pose, taught.pose, atol=1e-9)
    finally:
        cell.close()
    with pytest.raises(TargetError, match=r"a slot displacement is 2 or 3 finite numbers \(x, y\[, 0\]; m\)"):
        taught.moved_by(np.array([0.01, np.nan]))


def test_a_collection_at_moved_slots_moves_each_run_from_its_seed_the_labels_follow_and_it_ends_at_the_taught_slot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cfpred.data.collection import slot_shift_of

    cell = SimulatedWorkcell(seed=0)
    target = cell.teach()
    taught_slot = cell.layout.slot_position.copy()
    shifts: list[tuple[float, ...]] = []
    move_slot = cell.move_slot

    def recorded(shift: np.ndarray) -> None:
        shifts.append(tuple(np.asarray(shift)[:2]))
        move_slot(shift)

    monkeypatch.setattr(cell, "move_slot", recorded)
    config = dataclasses.replace(CONFIG, runs=3)
    try:
        collect_on_robot(tmp_path / "moved", config, cell, target, progress=False, slot_shift=0.015)
        np.testing.assert_array_equal(cell.layout.slot_position, taught_slot)  # the online stage starts there
        first = list(shifts)
        collect_on_robot(tmp_path / "again", config, cell, target, progress=False, slot_shift=0.015)
        with pytest.raises(FileExistsError):  # the same runs at the taught slot are another dataset
            collect_on_robot(tmp_path / "moved", config, cell, target, progress=False)
        with pytest.raises(ValueError, match=r"slot_shift must be a radius in \[0, 0.05\] m, got -0.01"):
            collect_on_robot(tmp_path / "x", config, cell, target, progress=False, slot_shift=-0.01)
        # At a moved slot, PBVS aims at the moved target and the labels are the simulator's success there.
        cell.move_slot(np.array([0.008, -0.006]))
        steps = pbvs_steps(cell, target.moved_by(np.array([0.008, -0.006])), SUCCESS_DEPTH, seeds=3)
    finally:
        cell.close()
    moves, puts_back = first[:-1], first[-1]
    assert len(moves) == 3 and len(set(moves)) == 3 and puts_back == (0.0, 0.0)  # one per run, then back
    assert all(0 < np.hypot(*shift) <= 0.015 for shift in moves) and shifts[4:8] == first  # from the runs' seeds
    assert all(label == truth for label, truth, _ in steps) and any(label for label, _, _ in steps)
    assert slot_shift_of(json.loads(load_dataset(tmp_path / "moved").metadata[ROBOT_KEY])) == 0.015
    assert slot_shift_of({"robot": "simulated"}) == 0.0
    assert not (tmp_path / "x").exists()  # refused before anything moved


def test_the_command_collects_at_moved_slots(tmp_path: Path) -> None:
    from cfpred.data.collection import slot_shift_of

    _, args = _taught_and_collect_args(tmp_path)
    result = CliRunner().invoke(cli, [*args, str(tmp_path / "moved"), "--slot-shift", "0.01"])
    assert result.exit_code == 0, result.output
    assert slot_shift_of(json.loads(load_dataset(tmp_path / "moved").metadata[ROBOT_KEY])) == 0.01
    refused = CliRunner().invoke(cli, [*args, str(tmp_path / "x"), "--slot-shift", "0.1"])
    assert refused.exit_code != 0 and "0.1 is not in the range 0.0<=x<=0.05" in refused.output
