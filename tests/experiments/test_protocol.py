"""``cfpred experiment protocol``: every stage of the real-world protocol at a tiny size, and a rerun that
redoes nothing."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import warnings
from pathlib import Path

import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.data import CollectionConfig, DatasetError
from cfpred.experiments.protocol import ARCHIVED_FILES, LABEL_DEPTH, PAIR_DATASET, ProtocolJob, run_protocol
from cfpred.experiments.protocol_report import protocol_report, protocol_table
from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS
from cfpred.sim.world import CONTROL_DT
from cfpred.task import SUCCESS_DEPTH
from tests.experiments.test_pipeline import TINY as PIPELINE_TINY

TINY = dataclasses.replace(
    PIPELINE_TINY,
    collection=CollectionConfig(runs=6),
    policy={**PIPELINE_TINY.policy, "steps": 200, "eval_interval": 200},
)
"""The pipeline test's sizes, with runs enough for success images in the classifiers' training episodes."""


def test_the_protocol_runs_every_stage_and_a_rerun_redoes_none(tmp_path: Path) -> None:
    job = ProtocolJob(out=tmp_path / "protocol", profile=TINY, classifier_steps=10, trials=1)
    figures = run_protocol(job)
    out = tmp_path / "protocol"
    for name in ("dataset", "gvf/model.pt", "classifiers/pair.json", "target.json", "policy/summary.json"):
        assert (out / name).exists(), name
    from cfpred.data import load_dataset
    from cfpred.data.dataset import ROBOT_KEY

    dataset = load_dataset(out / "dataset")
    assert "sim_state" not in dataset.infos  # collected through the robot's env
    noise = json.loads(dataset.metadata[ROBOT_KEY])["torque_noise"]  # the online stage's, offline too
    assert json.loads(dataset.metadata[ROBOT_KEY])["label_depth"] == LABEL_DEPTH == figures["label_depth"]
    assert noise == {"std": job.torque_noise_std, "bias": [job.torque_bias]}
    config = json.loads((out / "policy" / "config.json").read_text())["config"]
    assert config["robot"] == "simulated" and config["grasp_schedule"] == 0.84 and config["torque_noise_std"] > 0
    assert figures["steps"] == 200 and figures["robot_hours"] > 0 and figures["robot_hours_to_84"] is None
    assert figures["inserted_before_switch"] is None and figures["after_switch"] is None  # the grasp never changed
    assert {row["scenario"] for row in figures["scenarios"]} >= {"random_grasp", "peg_moved", "slot_moved"}
    assert 0 <= figures["final_inserted_rate_100"] <= 1  # the simulator's ground truth beside the pair's calls
    assert all(0 <= row["inserted_rate"] <= 1 for row in figures["scenarios"])
    assert all(sum(row["endings"].values()) == row["trials"] for row in figures["scenarios"])
    assert all(isinstance(row["depths_mm_called_not_inserted"], list) for row in figures["scenarios"])
    missed = [depth for row in figures["scenarios"] for depth in row["depths_mm_inserted_not_called"]]
    assert all(depth >= 20 for depth in missed)  # inserted by the ground truth: past the success depth
    assert figures["torque_thresholds"] == [2.5 * t for t in DEFAULT_TORQUE_THRESHOLDS]  # offline and online
    assert json.loads(dataset.metadata[ROBOT_KEY])["safety"]["torque_thresholds"] == figures["torque_thresholds"]
    table = protocol_table(figures)
    assert "robot hours to 84 % (the paper: 6.8)" in table and "not reached" in table
    assert "| torque noise and bias on F_t (Nm)" in table and "the simulator's ground truth" in table
    assert re.search(r"\| safety monitor's torque stop thresholds \(Nm\) +\| +50, 50, 45, 45, 40, 35, 30 ", table)
    assert "| Fig. 7 nominal: how the trials ended" in table
    assert re.search(r"\| depth of the offline runs' success labels \(mm; inserted from 20 mm\) +\| +25 ", table)
    assert re.search(r"\| the offline runs' grasps +\| +taught ", table) and "drawn_grasps" not in figures
    moved_row = r"\| radius of the offline runs' slot displacement \(m; 0: where the target was taught\) +\| +0 "
    assert re.search(moved_row, table) and "offline_slot_shift" not in figures
    assert re.search(r"\| the GVF reads the joint angles +\| +yes ", table) and "gvf_reads_joints" not in figures
    assert re.search(r"\| the grasp changes +\| +placed ", table) and "gripper_grasps" not in figures
    assert re.search(r"\| a safety stop or reflex in the learning +\| +a truncation ", table)
    assert re.search(r"\| frames in a row the pair must agree on +\| +5 ", table) and figures["success_frames"] == 5
    assert "| Fig. 7, all scenarios: calls without an insertion (the peg's depth; inserted from 20 mm)" in table
    assert "| Fig. 7, all scenarios: insertions not called (the peg's depth; inserted from 20 mm)" in table
    # The paper's timeline: the offline stages' robot and compute time, the online stage's.
    timeline = figures["timeline"]
    assert set(timeline["robot_hours"]) == {"teach", "collection"} and timeline["online_wall_hours"] > 0
    assert timeline["robot_hours"]["collection"] * 3600 >= dataset.num_transitions * CONTROL_DT - 2  # hours rounded
    assert set(timeline["compute_hours"]) == {"gvf", "classifiers"}
    offline = sum(timeline["robot_hours"].values()) + sum(timeline["compute_hours"].values())
    assert re.search(rf"\| timeline: offline hours in all \(the paper: 4.5\) +\| +{offline:.2f} ", table)
    assert re.search(r"\| timeline: hours in all, offline \+ online robot \(the paper: 13.2\) +\| +\d", table)
    policy_bytes = (out / "policy" / "policy.msgpack").read_bytes()
    results = tmp_path / "results"
    assert run_protocol(dataclasses.replace(job, results=results / "noisy")) == figures  # a rerun: nothing redone
    assert (out / "policy" / "policy.msgpack").read_bytes() == policy_bytes
    for name in ARCHIVED_FILES:
        assert (results / "noisy" / name).read_bytes() == (out / name).read_bytes(), name
    assert not (results / "noisy" / "policy" / "checkpoint").exists()  # small files only

    # Another online seed on the same offline stages, its grasps changed by the gripper: only the policy is
    # trained anew.
    again = tmp_path / "again"
    again.mkdir()
    for name in ("target.json", "dataset", "gvf", "classifiers"):
        (shutil.copytree if (out / name).is_dir() else shutil.copyfile)(out / name, again / name)
    offline = {path: path.stat().st_mtime_ns for path in again.rglob("*") if path.is_file()}
    reseeded = run_protocol(dataclasses.replace(job, out=again, policy_seed=1, gripper_grasps=True))
    assert all(path.stat().st_mtime_ns == mtime for path, mtime in offline.items())  # none written again
    assert reseeded["policy_seed"] == 1 and figures["policy_seed"] == 0
    config = json.loads((again / "policy" / "config.json").read_text())["config"]
    assert config["seed"] == 1 and config["grasp_width"] == 0.02 and reseeded["gripper_grasps"] is True
    assert re.search(r"\| the grasp changes +\| +by the gripper ", protocol_table(reseeded))
    assert reseeded["classifiers"] == figures["classifiers"]  # the same pair, measured the same
    no_timeline = r"\| timeline: offline hours in all \(the paper: 4.5\) +\| +n/a "  # copied without timeline.json
    assert re.search(no_timeline, protocol_table(reseeded))
    # More online steps (--steps) on a finished protocol: its online stage goes on from where it ended.
    longer = run_protocol(dataclasses.replace(job, out=again, policy_seed=1, gripper_grasps=True, policy_steps=300))
    assert longer["steps"] == 300 and longer["continued_at"] == [200] and "continued_at" not in reseeded
    assert all(path.stat().st_mtime_ns == mtime for path, mtime in offline.items())
    assert re.search(r"\| online steps +\| +300 \(continued at 200\) ", protocol_table(longer))
    assert re.search(r"\| the policy the Fig. 7 trials test +\| +the final one ", protocol_table(longer))
    # The Fig. 7 trials of the best evaluated policy: on a finished protocol, nothing trained again.
    policy_files = {path: path.stat().st_mtime_ns for path in (again / "policy").rglob("*") if path.is_file()}
    best = run_protocol(
        dataclasses.replace(
            job, out=again, policy_seed=1, gripper_grasps=True, policy_steps=300, kept_policy="best-evaluated"
        )
    )
    assert all(path.stat().st_mtime_ns == mtime for path, mtime in policy_files.items())
    assert best["kept_policy"] == "best-evaluated" and best["kept_policy_step"] in (200, 300)
    assert "kept_policy" not in longer and best["steps"] == longer["steps"]
    best_row = rf"\| the policy the Fig. 7 trials test +\| +the best evaluated \(step {best['kept_policy_step']}\) "
    assert re.search(best_row, protocol_table(best))
    # A labelling round at drawn grasps trains the pair again; the online stage reads that pair.
    labelled = tmp_path / "labelled"
    shutil.copytree(again, labelled, ignore=shutil.ignore_patterns("policy"))
    with_labels = run_protocol(dataclasses.replace(job, out=labelled, label_rounds=1, label_episodes=2))
    assert [r["episodes"] for r in with_labels["label_rounds"]] == [2]
    assert (labelled / "grasp_labels" / "round_0" / "round.json").is_file()
    config = json.loads((labelled / "policy" / "config.json").read_text())["config"]
    assert Path(config["success_classifiers"]).name == "classifiers_labelled_1"
    assert with_labels["classifiers"] == json.loads((labelled / "classifiers_labelled_1" / "pair.json").read_text())
    assert "operator_labels" in with_labels["classifiers"] or with_labels["label_rounds"][0]["calls"] == 0
    assert re.search(
        r"\| labelling rounds at drawn grasps \(PBVS episodes each\) +\| +1 \(2\) ", protocol_table(with_labels)
    )
    with pytest.raises(ValueError, match="label_rounds must be >= 0"):
        ProtocolJob(out=labelled, profile=TINY, label_rounds=-1)
    with pytest.raises(ValueError, match="kept_policy must be one of final, best-evaluated, got 'latest'"):
        ProtocolJob(out=labelled, profile=TINY, kept_policy="latest")  # type: ignore[arg-type]

    quiet = dataclasses.replace(job, out=again, policy_seed=1, torque_noise_std=0.0, torque_bias=0.0)
    with pytest.raises(
        DatasetError, match=r"collected with torque noise \{'bias': \[0.5\], 'std': 0.3\}, this protocol asks for None"
    ):
        run_protocol(quiet)  # offline data from another torque estimate than the online stage's
    example = dataclasses.replace(job, out=again, policy_seed=1, torque_thresholds=DEFAULT_TORQUE_THRESHOLDS)
    with pytest.raises(DatasetError, match=r"collected with the torque stop \(Nm\) \[50.0, .* asks for \[20.0, "):
        run_protocol(example)  # nor from another torque stop
    at_the_task = dataclasses.replace(job, out=again, policy_seed=1, label_depth=SUCCESS_DEPTH)
    with pytest.raises(
        DatasetError, match=r"success labels at \(m\) 0.025, this protocol asks for 0.02: pass --label-d"
    ):
        run_protocol(at_the_task)  # nor with success labels at another depth
    with pytest.raises(ValueError, match=r"label_depth must be in \[SUCCESS_DEPTH = 0.02, the hole's depth 0.04\)"):
        ProtocolJob(out=again, profile=TINY, label_depth=0.04)
    drawn = dataclasses.replace(job, out=again, policy_seed=1, drawn_grasps=True)
    with pytest.raises(DatasetError, match=r"with the grasps the taught grasp, this protocol asks for drawn grasps"):
        run_protocol(drawn)  # nor at other grasps
    moved = dataclasses.replace(job, out=again, policy_seed=1, offline_slot_shift=0.01)
    with pytest.raises(DatasetError, match=r"displacement radius \(m\) 0.0, this protocol asks for 0.01: pass --offl"):
        run_protocol(moved)  # nor at other slots
    from cfpred.gvf import GVFModelError

    with pytest.raises(GVFModelError, match=r"gvf reads the joints, unlike this run's GVF"):
        run_protocol(dataclasses.replace(job, out=again, policy_seed=1, gvf_reads_joints=False))

    # The archived runs side by side, one column each; runs with other figures are refused.
    shutil.copytree(results / "noisy", results / "quiet")
    plot = tmp_path / "fig6.png"
    arguments = ["experiment", "protocol-report", "--results", str(results), "--plot", str(plot)]
    report = CliRunner().invoke(cli, arguments)
    assert report.exit_code == 0, report.output
    assert plot.read_bytes().startswith(b"\x89PNG")
    header = [cell.strip() for cell in report.output.splitlines()[0].strip("|").split("|")]
    assert header == ["figure", "noisy", "quiet"]
    outcomes = report.output.split("noisy:\n", 1)[1].splitlines()  # the first run's training outcomes
    episodes = len((results / "noisy" / "policy" / "episodes.csv").read_text().splitlines()) - 1
    assert outcomes[0].startswith("| online steps | episodes |")
    cells = dict(zip(*([cell.strip() for cell in line.strip("|").split("|")] for line in outcomes[0:3:2])))
    assert (cells["online steps"], cells["episodes"]) == ("0k to 20k", str(episodes))
    torque_stops = int(cells["torque stop (by joint)"].split()[0])
    endings = [cells[name] for name in ("called success", "workspace stop", "reflex", "time limit")]
    assert sum(map(int, endings)) + torque_stops == episodes  # each episode ends one way
    targets = CliRunner().invoke(cli, ["experiment", "protocol-report", "--results", str(results), "--targets"])
    assert targets.exit_code == 0, targets.output
    target_header = [cell.strip() for cell in targets.output.splitlines()[0].strip("|").split("|")]
    assert target_header == ["target", "noisy", "quiet", "met"]
    assert targets.output.splitlines()[-1].startswith("| every target ")
    chosen = CliRunner().invoke(cli, ["experiment", "protocol-report", "--results", str(results), "--runs", "quiet"])
    assert chosen.exit_code == 0 and chosen.output.splitlines()[0].split("|")[2].strip() == "quiet", chosen.output
    with pytest.raises(
        FileNotFoundError, match=r"no archived protocol run \['loud'\] .* there are \['noisy', 'quiet'\]"
    ):
        protocol_report(results, ["loud"])
    other = json.loads((results / "quiet" / "protocol.json").read_text())
    (results / "quiet" / "protocol.json").write_text(json.dumps({**other, "scenarios": other["scenarios"][:1]}))
    with pytest.raises(ValueError, match="quiet lists other figures than noisy"):
        protocol_report(results)
    with pytest.raises(FileNotFoundError, match="no archived protocol run"):
        protocol_report(tmp_path / "nothing")


def test_offline_runs_at_drawn_grasps_and_moved_slots_can_leave_the_pair_runs_of_its_own_at_the_taught_ones(
    tmp_path: Path,
) -> None:
    from cfpred.data import load_dataset
    from cfpred.data.collection import drawn_grasps_of, slot_shift_of
    from cfpred.data.dataset import ROBOT_KEY

    out = tmp_path / "paired"
    job = ProtocolJob(out=out, profile=TINY, classifier_steps=10, trials=1, drawn_grasps=True, offline_slot_shift=0.01)
    figures = run_protocol(dataclasses.replace(job, pair_runs="taught", stop_penalty=4.0))
    robot, pair_robot = (json.loads(load_dataset(out / name).metadata[ROBOT_KEY]) for name in ("dataset", PAIR_DATASET))
    assert drawn_grasps_of(robot) and slot_shift_of(robot) == 0.01 == figures["offline_slot_shift"]
    assert not drawn_grasps_of(pair_robot) and slot_shift_of(pair_robot) == 0.0  # the taught grasp and slot
    for classifier in ("first", "second"):
        trained_on = json.loads((out / "classifiers" / classifier / "config.json").read_text())["dataset"]
        assert Path(trained_on).name == PAIR_DATASET and figures["pair_runs"] == "taught"
    config = json.loads((out / "policy" / "config.json").read_text())["config"]
    assert Path(config["prior_data"]).name == "dataset"  # psi and the prior data keep the drawn grasps
    assert config["stop_penalty"] == 4.0 == figures["stop_penalty"]
    robot_hours = figures["timeline"]["robot_hours"]
    assert set(robot_hours) == {"teach", "collection", "pair_collection"}
    offline = robot_hours["teach"] + robot_hours["collection"] + robot_hours["pair_collection"]
    both = rf"\| +{offline:.2f} \({robot_hours['teach']:.2f} \+ {offline - robot_hours['teach']:.2f} \+ 0.00\) "
    assert re.search(both, protocol_table(figures))  # both collections counted
    table = protocol_table(figures)
    assert re.search(r"\| the classifier pair's offline runs +\| +its own, at the taught grasp and slot ", table)
    assert re.search(r"\| a safety stop or reflex in the learning +\| +a failure, reward -4 ", table)
    assert re.search(
        r"\| radius of the offline runs' slot displacement \(m; 0: where the target was taught\) +\| +0.01 ", table
    )
    with pytest.raises(ValueError, match="the offline runs here are already at the taught grasp and slot"):
        ProtocolJob(out=out, profile=TINY, pair_runs="taught")
    with pytest.raises(ValueError, match=r"offline_slot_shift must be a radius in \[0, 0.05\] m, got 0.1"):
        ProtocolJob(out=out, profile=TINY, offline_slot_shift=0.1)  # refused before anything is collected
    with pytest.raises(ValueError, match="pair_runs must be one of shared, taught, got 'own'"):
        ProtocolJob(out=out, profile=TINY, pair_runs="own")  # type: ignore[arg-type]
    refused = CliRunner().invoke(cli, ["experiment", "protocol", "--out", str(tmp_path / "x"), "--pair-runs", "taught"])
    assert refused.exit_code == 2 and "already at the taught grasp and slot" in refused.output


def test_the_insertion_curve_is_computed_as_the_trainer_computes_its_success_rate() -> None:
    """Fig. 6's dotted line (the simulator's insertions) and its solid one (the trainer's logged rate) are the
    same statistic: on a committed run, the helper gives the logged success rate back exactly."""
    import numpy as np

    from cfpred.experiments.protocol_report import _last_window_rate
    from cfpred.rl.run_dir import read_episodes

    episodes = read_episodes(Path(__file__).parents[2] / "results/protocol/no_noise/policy")
    logged = np.array([e.success_rate_100 for e in episodes])
    np.testing.assert_array_equal(_last_window_rate([e.success for e in episodes]), logged)


def test_the_insertion_rate_before_the_switch_is_over_the_100_episodes_before_it() -> None:
    """On a committed run whose grasp changed at episode 873: its 100 episodes before, by the ground truth."""
    from cfpred.experiments.protocol import inserted_before_switch
    from cfpred.rl.run_dir import read_episodes

    run = Path(__file__).parents[2] / "results/protocol/no_noise_thresholds_2.5x/policy"
    episodes = read_episodes(run)
    switch = [e.grasp_randomized for e in episodes].index(True)
    assert switch == 872 and episodes[switch - 1].step == 49494
    expected = sum(bool(e.inserted) for e in episodes[switch - 100 : switch]) / 100
    assert inserted_before_switch(run) == expected == 0.67


def test_from_the_switch_on_false_calls_are_counted_per_20k_steps_of_the_episodes_after_it() -> None:
    """On the same committed run: its episodes from 873 on, which began at step 49,494."""
    from cfpred.experiments.protocol import after_switch
    from cfpred.rl.run_dir import read_episodes

    run = Path(__file__).parents[2] / "results/protocol/no_noise_thresholds_2.5x/policy"
    after = read_episodes(run)[872:]
    false_calls = sum(e.success and not e.inserted for e in after)
    assert after[-1].step == 99_976 and false_calls > 0  # the last logged episode's end
    assert after_switch(run) == {
        "false_calls_per_20k": round(false_calls * 20_000 / (99_976 - 49_494), 1),
        "inserted_rate": round(sum(bool(e.inserted) for e in after) / len(after), 3),
    }


def test_a_review_of_the_doubtful_calls_counts_what_it_would_have_asked_from_the_switch_on(tmp_path: Path) -> None:
    """A log written as the trainer writes it: two episodes before the switch (not counted), then four calls at
    confidences 0.95 (not inserted), 0.995, 0.9999 (not inserted) and 1.0 and a torque stop, over 500 steps and
    0.01 robot hours; every bound counts the calls below it, and which of them had no insertion."""
    from cfpred.experiments.protocol import operator_review
    from cfpred.experiments.protocol_report import _review_text, doubtful_call_review
    from cfpred.rl.run_dir import write_logs

    def row(step: int, switched: bool, confidence: float | str, inserted: bool, seconds: float) -> dict:
        ended = "success" if confidence != "" else "torque stop, joint 2"
        success = confidence != ""
        return {
            "step": step, "episode": step // 100, "success": success, "return": 0.0, "length": 100,
            "success_rate_100": 0.5, "grasp_randomized": switched, "robot_seconds": seconds, "ended_by": ended,
            "call_confidence": confidence, "inserted": inserted, "insertion_depth_mm": 21.0 if inserted else 19.0,
        }  # fmt: skip

    rows = [row(100, False, 0.5, False, 3.6), row(200, False, "", False, 7.2)]
    rows += [row(300, True, 0.95, False, 14.4), row(400, True, 0.995, True, 21.6), row(500, True, 0.9999, False, 28.8)]
    rows += [row(600, True, 1.0, True, 36.0), row(700, True, "", False, 43.2)]
    write_logs(tmp_path, rows, [])
    text = doubtful_call_review(tmp_path)
    assert text is not None and text.startswith("from the grasp switch on (500 steps, 4 calls, 2 without an insertion")
    assert "median 0.9749; quartiles of the confidence of every call: 0.9838, 0.9974, 0.9999)" in text
    table = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in text.splitlines()[3:]}
    assert table["below 0.9"] == ["0.0", "0", "0 of 2", "80.0"]  # 2 calls in 500 steps: 80 per 20k
    assert table["below 0.99"] == ["40.0", f"{1 / 0.01:.0f}", "1 of 2", "40.0"]  # 36 s - 7.2 s of robot time
    assert table["below 0.9999"] == ["80.0", f"{2 / 0.01:.0f}", "1 of 2", "40.0"]
    assert table["every call"] == ["160.0", f"{4 / 0.01:.0f}", "2 of 2", "0.0"]
    review = [{**r, "review": "overruled" if r["call_confidence"] == 0.95 else ""} for r in rows]
    write_logs(tmp_path, review, [])
    answers = operator_review(tmp_path, 0.99)
    assert answers == {"review_below": 0.99, "answers": 1, "overruled": 1, "answers_per_robot_hour": 83.3}
    assert _review_text(answers) == "calls below 0.99: 1 answers (1 overruled), 83 per robot hour"
    assert _review_text(None) == "none"
    every_call_right = [{**r, "inserted": r["success"]} for r in rows]
    write_logs(tmp_path, every_call_right, [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no median of an empty list where no call was wrong
        text = doubtful_call_review(tmp_path)
    assert text is not None and "4 calls, 0 without an insertion; quartiles" in text
    unswitched = [{**r, "grasp_randomized": False} for r in rows]
    write_logs(tmp_path, unswitched, [])
    assert doubtful_call_review(tmp_path) is None
