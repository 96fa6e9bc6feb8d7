"""The learner on another Ray node: a local cluster of two nodes on loopback (a head, and a worker with the
learner's resource), started and stopped by the test; ``train-policy --robot simulated`` (the real robot's
env on the simulated workcell, as an arm would run) learns the parallel learner's policy, and a learner
killed mid-run ends the run with a clear error and resumes to the uninterrupted run."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cfpred.rl import ray_learner
from cfpred.rl.ray_learner import LEARNER_RESOURCE, LearnerLost, RayLearner
from cfpred.rl.train import train_policy
from tests.configs import small_run
from tests.robot.classifiers import taught_target_and_pair


@pytest.fixture(scope="module")
def two_node_cluster():
    """A head node without CPUs for tasks and a worker node holding the learner's resource."""
    import ray
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
    worker = cluster.add_node(num_cpus=1, resources={LEARNER_RESOURCE: 1})
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    try:
        yield cluster.address, worker.node_id
    finally:
        ray.shutdown()
        cluster.shutdown()


@pytest.fixture(scope="module")
def robot_inputs(tiny_gvf_dir: Path, tmp_path_factory) -> dict[str, str]:
    """The robot run's inputs: the GVF, a target taught on the simulated workcell and a classifier pair
    that never calls success (so that every episode runs to its time limit or a stop)."""
    target, classifiers = taught_target_and_pair(tmp_path_factory.mktemp("robot"), bias=-5.0)
    return {"gvf": str(tiny_gvf_dir), "target": str(target), "success_classifiers": str(classifiers)}


def _config(inputs: dict[str, str], address: str | None):
    return small_run(
        **inputs,
        robot="simulated",
        steps=300,
        eval_interval=300,
        train_freq=2,
        gradient_steps=2,
        parallel=True,
        learner_address=address,
    )


@pytest.fixture(scope="module")
def ray_run(two_node_cluster, robot_inputs: dict[str, str], tmp_path_factory) -> tuple[Path, dict, list[str]]:
    """A finished run with the learner on the cluster's worker node, and the nodes its learners ran on."""
    address, _ = two_node_cluster
    nodes: list[str] = []
    original = RayLearner.__init__

    def recording(self, agent, config):
        original(self, agent, config)
        nodes.append(self.node)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(RayLearner, "__init__", recording)
        run = tmp_path_factory.mktemp("ray") / "run"
        summary = train_policy(_config(robot_inputs, address), run, progress=False)
    return run, summary, nodes


@pytest.mark.two_cores
def test_the_ray_learner_learns_the_parallel_learners_policy_on_the_other_node(
    two_node_cluster, ray_run, robot_inputs: dict[str, str], tmp_path: Path
) -> None:
    address, worker_node = two_node_cluster
    run, on_ray, nodes = ray_run
    in_a_child = train_policy(_config(robot_inputs, None), tmp_path / "child", progress=False)
    assert nodes == [worker_node]  # the learner ran on the node with its resource
    assert on_ray["policy_sha256"] == in_a_child["policy_sha256"]  # the same protocol, the same policy
    assert (run / "episodes.csv").read_text() == (tmp_path / "child" / "episodes.csv").read_text()
    assert json.loads((run / "config.json").read_text())["config"]["learner_address"] == address


@pytest.mark.two_cores
def test_a_killed_learner_ends_the_run_clearly_and_the_run_resumes_to_the_uninterrupted_one(
    two_node_cluster, ray_run, robot_inputs: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import ray

    address, _ = two_node_cluster
    config = _config(robot_inputs, address)
    whole_run, whole, _ = ray_run
    run = tmp_path / "run"
    original = RayLearner.update

    def killed_at_250(self, step):
        if step == 250:
            ray.kill(self.actor)  # as when the learner's host goes down
            monkeypatch.setattr(ray_learner, "ANSWER_TIMEOUT", 60.0)  # a bound on the wait, not on the start
        original(self, step)

    with monkeypatch.context() as patch:
        patch.setattr(RayLearner, "update", killed_at_250)
        with pytest.raises(LearnerLost, match="is gone"):
            train_policy(config, run, progress=False)
    assert json.loads((run / "checkpoint" / "state.json").read_text())["steps"] == 200
    resumed = train_policy(config, run, resume=True, progress=False)
    assert resumed["policy_sha256"] == whole["policy_sha256"]
    assert _episodes_but_robot_time(run) == _episodes_but_robot_time(whole_run)


def _episodes_but_robot_time(run: Path) -> list[dict[str, str]]:
    """episodes.csv without the arm's time: a resumed robot run's first reset moves from another pose."""
    with open(run / "episodes.csv") as file:
        return [{key: value for key, value in row.items() if key != "robot_seconds"} for row in csv.DictReader(file)]


def test_a_learner_on_ray_is_the_parallel_learner() -> None:
    with pytest.raises(ValueError, match="add --parallel"):
        small_run(state="true_pose", reward="oracle", learner_address="local")
