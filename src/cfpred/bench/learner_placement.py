"""Where the learner runs: in a child process over a pipe (``--parallel``) against a Ray actor on another
node of a local two-node cluster (``--learner-address``), the loop's env steps/s and how long each update
keeps it.

Both learners answer update ``k - 1`` when the loop asks for update ``k`` (a lag of one update by protocol,
so the two learn the same policy, ``tests/rl/test_ray_learner.py``); what differs is the transport: a pipe
against Ray's object store and scheduler. The Ray cluster is a head node without CPUs for tasks and a worker
node holding the learner's resource, both on this machine, as ``ray start`` would make them on two hosts.
The run is the profiles' learner (CrossQ, 8 gradient steps every 4 env steps) on [psi, F].
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.tables import format_table


def _rate(gvf_dir: Path, steps: int, address: str | None) -> dict[str, float]:
    """The loop's env steps/s and the mean and 95th percentile of the time an update call keeps it (ms)."""
    from cfpred.bench.online_speed import trainer_steps_per_second
    from cfpred.experiments.pipeline import ONLINE_AGENT
    from cfpred.rl.config import PolicyTrainConfig

    config = PolicyTrainConfig(
        gvf=str(gvf_dir),
        learning_starts=300,
        steps=10**9,
        eval_interval=10**9,
        parallel=True,
        learner_address=address,
        **ONLINE_AGENT,
    )
    waits: list[float] = []
    rate = trainer_steps_per_second(config, steps, waits)
    return {
        "steps_per_s": rate,
        "update_ms": 1e3 * float(np.mean(waits)),
        "update_ms_p95": 1e3 * float(np.percentile(waits, 95)),
    }


def measure(steps: int = 2000) -> dict[str, Any]:
    """Times the loop with each learner, the child process first; returns the figures."""
    import ray
    from ray.cluster_utils import Cluster

    from cfpred.bench.online_speed import save_untrained_gvf
    from cfpred.rl.ray_learner import LEARNER_RESOURCE

    with tempfile.TemporaryDirectory() as scratch:
        save_untrained_gvf(Path(scratch))
        figures: dict[str, Any] = {"steps": steps, "child": _rate(Path(scratch), steps, None)}
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
        try:
            cluster.add_node(num_cpus=1, resources={LEARNER_RESOURCE: 1})
            ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
            figures["ray"] = _rate(Path(scratch), steps, cluster.address)
        finally:
            ray.shutdown()
            cluster.shutdown()
    return figures


def report(figures: dict[str, Any]) -> str:
    """The benchmark table: each learner's loop speed, its ratio to the child process's, and the update's wait."""
    labels = {
        "child": "child process over a pipe (--parallel)",
        "ray": "Ray actor on the worker node (--learner-address)",
    }
    base = figures["child"]["steps_per_s"]
    rows = [
        [label, figures[key]["steps_per_s"], figures[key]["steps_per_s"] / base, figures[key]["update_ms"],
         figures[key]["update_ms_p95"]]
        for key, label in labels.items()
    ]  # fmt: skip
    return (
        f"The loop with the learner elsewhere, {figures['steps']} timed env steps, lag 1 update by protocol\n"
        + format_table(["learner", "env steps/s", "ratio", "update call (ms, mean)", "update call (ms, p95)"], rows)
    )
