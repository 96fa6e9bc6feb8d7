"""GVF training and the online loop beside other work: their speed with the cores idle and beside a busy
process, and the ratio of the two.

Each measurement runs in a fresh process (so torch and XLA size their threads there, as a ``cfpred``
command does), unpinned on every core of this process's affinity mask; the busy process is a pure-Python
loop on no core in particular, as a user's other job would be. Rows:

- *cfpred's threads*: :func:`cfpred.threads.thread_count`, one thread per core that other work leaves
  idle (idle: every core of the mask; beside the busy process: one fewer);
- *a thread per core*: ``CFPRED_THREADS`` set to the mask's size, what cfpred did before.

The target: beside the busy process, at least 0.5 of the idle speed.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from cfpred.tables import format_table

BUSY_LOOP = "while True: pass"
"""What the busy process runs: one core's worth of work that never waits."""
WORKLOADS = {"gvf": "GVF training (updates/s)", "online": "online loop, CrossQ on [psi, F] (env steps/s)"}
POLICIES = {"cfpred": "cfpred's threads (idle cores)", "per_core": "a thread per core (before)"}


def _gvf_rate(dataset_dir: str, steps: int) -> float:
    """Updates/s of the GVF learner (discriminator step and importance-resampled TD step) on a dataset, as
    ``cfpred bench gvf`` times them."""
    from cfpred.bench.gvf_speed import corrected_learner, full_update, mean_seconds
    from cfpred.data import load_dataset

    with tempfile.TemporaryDirectory() as scratch:
        learner = corrected_learner(load_dataset(dataset_dir), Path(scratch) / "model", steps)
        return 1.0 / mean_seconds(lambda: full_update(learner), steps)


def _online_rate(gvf_dir: str, steps: int) -> float:
    """Env steps/s of cfpred's training loop (CrossQ, one gradient step per env step) on [psi, F], after
    its warm-up and compilation."""
    from cfpred.bench.online_speed import trainer_steps_per_second
    from cfpred.rl.config import PolicyTrainConfig

    config = PolicyTrainConfig(gvf=gvf_dir, algo="crossq", learning_starts=300, steps=10**9, eval_interval=10**9)
    return trainer_steps_per_second(config, steps)


def _measure_in_child(workload: str, source: str, steps: int, threads: str | None, out: Any) -> None:
    """A child's measurement: its thread count as cfpred chooses it (or ``threads``), then the rate."""
    if threads is not None:
        os.environ["CFPRED_THREADS"] = threads
    from cfpred.threads import use_available_cores

    chosen = use_available_cores()
    rate = _gvf_rate(source, steps) if workload == "gvf" else _online_rate(source, steps)
    out.send((chosen, rate))


def _measure(workload: str, source: str, steps: int, threads: str | None) -> tuple[int, float]:
    """Runs :func:`_measure_in_child` in a fresh (spawned) process; returns its threads and rate."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_measure_in_child, args=(workload, source, steps, threads, send))
    child.start()
    result = receive.recv()
    child.join()
    return result


def _inputs(scratch: Path) -> dict[str, str]:
    """A small real dataset for the GVF workload and an (untrained) GVF model for the online one."""
    from cfpred.bench.online_speed import save_untrained_gvf
    from cfpred.data import CollectionConfig, collect

    dataset = collect(scratch / "data", CollectionConfig(runs=4, seed=0), progress=False)
    return {"gvf": str(dataset), "online": str(save_untrained_gvf(scratch / "gvf"))}


def measure(steps: int = 200) -> dict[str, Any]:
    """Times each workload under each thread policy, with the cores idle and beside the busy process;
    returns the figures (rates and the threads each process chose)."""
    cores = len(os.sched_getaffinity(0))
    figures: dict[str, Any] = {"cores": cores, "steps": steps}
    with tempfile.TemporaryDirectory() as scratch:
        sources = _inputs(Path(scratch))
        for workload in WORKLOADS:
            work_steps = steps if workload == "gvf" else 10 * steps
            for policy in POLICIES:
                threads = str(cores) if policy == "per_core" else None
                for beside in ("idle", "busy"):
                    busy = subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) if beside == "busy" else None
                    try:
                        if busy is not None:
                            time.sleep(1.0)  # under way before the child looks at the cores
                        chosen, rate = _measure(workload, sources[workload], work_steps, threads)
                    finally:
                        if busy is not None:
                            busy.kill()
                            busy.wait()
                    figures[f"{workload}/{policy}/{beside}"] = {"threads": chosen, "rate": rate}
    return figures


def report(figures: dict[str, Any]) -> str:
    """The benchmark table: each workload and policy idle and beside the busy process, and the ratio."""
    rows = []
    for workload, label in WORKLOADS.items():
        for policy, policy_label in POLICIES.items():
            idle, busy = (figures[f"{workload}/{policy}/{beside}"] for beside in ("idle", "busy"))
            rows.append(
                [
                    label,
                    policy_label,
                    f"{idle['rate']:.1f} ({idle['threads']})",
                    f"{busy['rate']:.1f} ({busy['threads']})",
                    busy["rate"] / idle["rate"],
                ]
            )
    return (
        f"Speed idle and beside one busy process on {figures['cores']} cores (threads in brackets); target: "
        "ratio >= 0.5\n" + format_table(["workload", "threads", "idle", "beside a busy process", "ratio"], rows)
    )
