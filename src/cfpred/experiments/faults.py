"""Fault injection: kill the long jobs at random moments and damage their outputs, and count what survives.

*Kills.* Each long job (``collect``, ``train-gvf``, ``train-policy`` and the pipeline, at small sizes) runs
once uninterrupted; then, per trial, it is started as its own process, killed with SIGKILL after a random
delay (uniform over the uninterrupted run's duration), and run again (``--resume`` for a policy) until it
finishes. A trial counts as *identical* when the result equals the uninterrupted one: the same dataset
arrays, the same model weights, the same policy and episodes.

*Damage and edits.* Copies of each kind of finished directory get one random byte inverted in one of its
protected files, or a hand edit (:mod:`cfpred.experiments.damage`), and are read back as a later stage
reads them: *detected*, *harmless* (read back as the original) or *silently accepted*, the number that
must be 0.

Every random draw (delays, offsets) comes from the seed. ``cfpred experiment faults`` prints the table.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.experiments.damage import same
from cfpred.rl.run_dir import EPISODES_FILE, POLICY_FILE
from cfpred.seeding import stream_rng
from cfpred.tables import format_table


@dataclasses.dataclass(frozen=True)
class Job:
    """A long job of the command line, at a small size.

    Attributes:
        name: Its name in the table.
        arguments: The ``cfpred`` arguments that write ``out`` (inputs from ``inputs``).
        resume_flag: Extra arguments of a run after a kill (``--resume`` for a policy).
        result: What to compare of a finished ``out``.
    """

    name: str
    arguments: Callable[[Path, dict[str, Path]], list[str]]
    resume_flag: tuple[str, ...]
    result: Callable[[Path], Any]


def _dataset_result(out: Path) -> list[np.ndarray]:
    from cfpred.data import load_dataset

    dataset = load_dataset(out)
    return [dataset.actions, dataset.rewards, *dataset.observations.values(), *dataset.infos.values()]


def _gvf_result(out: Path) -> list[np.ndarray]:
    from cfpred.gvf import load

    return [tensor.numpy() for tensor in load(out).state_dict().values()]


def _policy_result(out: Path) -> list[Any]:
    return [(out / POLICY_FILE).read_bytes(), (out / EPISODES_FILE).read_text()]


def _pipeline_result(out: Path) -> list[Any]:
    return [*_dataset_result(out / "dataset"), *_gvf_result(out / "gvf"), *_policy_result(out / "policy")]


_TINY_PROFILE = (
    "from cfpred.data import CollectionConfig; from cfpred.gvf import GVFTrainConfig; "
    "from cfpred.experiments.pipeline import PipelineProfile, run_pipeline; import sys; "
    "run_pipeline(sys.argv[1], PipelineProfile(collection=CollectionConfig(runs=4), gvf=GVFTrainConfig(steps=30), "
    "policy={'steps': 300, 'eval_interval': 300, 'learning_starts': 100, 'batch_size': 32, 'buffer_size': 2000}, "
    "eval_states=2, eval_rollouts=1, eval_horizon=5, prior_data=True, parallel=False), 0)"
)

JOBS: dict[str, Job] = {
    "collect": Job(
        "collect", lambda out, _: ["collect", "--out", str(out), "--runs", "6", "--seed", "3"], (), _dataset_result
    ),
    "train-gvf": Job(
        "train-gvf",
        lambda out, inputs: [
            "train-gvf",
            "--dataset",
            str(inputs["dataset"]),
            "--out",
            str(out),
            "--steps",
            "40",
            "--batch-size",
            "16",
            "--checkpoint-interval",
            "5",
        ],
        (),
        _gvf_result,
    ),
    "train-policy": Job(
        "train-policy",
        lambda out, inputs: [
            "train-policy",
            "--gvf",
            str(inputs["gvf"]),
            "--out",
            str(out),
            "--steps",
            "400",
            "--learning-starts",
            "100",
            "--checkpoint-interval",
            "100",
            "--seed",
            "1",
        ],
        ("--resume",),
        _policy_result,
    ),
    "pipeline": Job("pipeline", lambda out, _: ["-c", _TINY_PROFILE, str(out)], (), _pipeline_result),
}
"""The long jobs, each writing its ``out``; ``pipeline`` runs a tiny profile through ``run_pipeline``."""


def _command(job: Job, out: Path, inputs: dict[str, Path], resume: bool) -> list[str]:
    arguments = job.arguments(out, inputs)
    if job.name == "pipeline":
        return [sys.executable, *arguments]
    return [sys.executable, "-m", "cfpred", *arguments, *(job.resume_flag if resume else ())]


def _run(command: list[str]) -> None:
    subprocess.run(command, check=True, capture_output=True)


def kill_trials(job: Job, work: Path, inputs: dict[str, Path], trials: int, seed: int) -> dict[str, Any]:
    """``trials`` kill-and-resume trials of ``job`` in ``work``; returns its table row's figures."""
    reference = work / f"{job.name}-uninterrupted"
    started = time.perf_counter()
    _run(_command(job, reference, inputs, resume=False))
    duration = time.perf_counter() - started
    expected = job.result(reference)
    rng = stream_rng(seed, f"faults-{job.name}")
    resumed = identical = 0
    for trial in range(trials):
        out = work / f"{job.name}-{trial}"
        command = _command(job, out, inputs, resume=False)
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.0, duration))
        process.send_signal(signal.SIGKILL)
        process.wait()
        if process.returncode != 0:  # killed (else it had finished before the signal)
            try:
                _run(_command(job, out, inputs, resume=out.exists()))
            except subprocess.CalledProcessError:
                continue
        resumed += 1
        identical += same(job.result(out), expected)
        shutil.rmtree(out, ignore_errors=True)
    return {"job": job.name, "trials": trials, "resumed": resumed, "identical": identical, "seconds": duration}


def run_faults(
    work: Path, kills: int = 20, damages: int = 50, seed: int = 0, jobs: tuple[str, ...] = tuple(JOBS)
) -> dict[str, list[dict[str, Any]]]:
    """The kill trials of ``jobs``, then ``damages`` one-byte damages of each kind of directory and every hand
    edit of :data:`cfpred.experiments.damage.EDITS`, in ``work`` (emptied first). Every job runs
    uninterrupted at least: the damages need its output.

    Raises:
        ValueError: an unknown job.
    """
    from cfpred.experiments import damage

    unknown = sorted(set(jobs) - set(JOBS))
    if unknown:
        raise ValueError(f"unknown jobs {unknown}; choose from {', '.join(JOBS)}")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    inputs = {"dataset": work / "collect-uninterrupted", "gvf": work / "train-gvf-uninterrupted"}
    killed = [kill_trials(job, work, inputs, kills if name in jobs else 0, seed) for name, job in JOBS.items()]
    outputs = {
        "dataset": (inputs["dataset"], damage.read_dataset),
        "GVF model": (inputs["gvf"], damage.read_gvf),
        "policy run": (work / "train-policy-uninterrupted", damage.read_run),
        "pipeline": (work / "pipeline-uninterrupted", damage.read_pipeline),
    }
    damaged = [damage.damage_trials(kind, path, read, work, damages, seed) for kind, (path, read) in outputs.items()]
    damaged.append(
        damage.damage_trials(
            "GVF checkpoint (resumed)", inputs["gvf"], damage.resume_gvf, work, damages, seed, [Path("checkpoint.pt")]
        )
    )
    edited = [damage.edit_trials(kind, path, read, work) for kind, (path, read) in outputs.items()]
    return {"kills": [row for row in killed if row["job"] in jobs], "damage": damaged, "edits": edited}


def report(figures: dict[str, list[dict[str, Any]]]) -> str:
    """The three tables, then the figures as one JSON line."""
    kills = format_table(
        ["job", "kill -9 trials", "resumed to the end", "identical to uninterrupted", "uninterrupted (s)"],
        [[r["job"], r["trials"], r["resumed"], r["identical"], round(r["seconds"], 1)] for r in figures["kills"]],
    )
    outcomes = ["detected", "harmless (reads the original)", "silently accepted"]
    damage = format_table(
        ["damaged", "protected files", "one-byte damages", *outcomes],
        [
            [r["kind"], r["files"], r["trials"], r["detected"], r["harmless"], r["silently accepted"]]
            for r in figures["damage"]
        ],
    )
    edits = format_table(
        ["edited", "hand edits", *outcomes],
        [[r["kind"], r["trials"], r["detected"], r["harmless"], r["silently accepted"]] for r in figures["edits"]],
    )
    return f"{kills}\n\n{damage}\n\n{edits}\n{json.dumps(figures)}"
