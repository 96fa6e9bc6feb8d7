"""Fault injection: kill the long jobs at random moments and damage their outputs, and count what survives.

*Kills.* Each long job (``collect``, ``train-gvf``, ``train-policy`` and the pipeline, at small sizes) runs
once uninterrupted; then, per trial, it is started as its own process, killed with SIGKILL after a random
delay (uniform over the uninterrupted run's duration), and run again (``--resume`` for a policy) until it
finishes. A trial counts as *identical* when the result equals the uninterrupted one: the same dataset
arrays, the same model weights, the same policy and episodes.

*Damage.* Copies of a dataset and of a GVF model get one random byte inverted each (at a uniform offset of
the data file or of ``model.pt``) and are loaded. A damaged copy is *detected* when loading refuses it,
*harmless* when it loads to exactly the original (the byte lay where no array is, e.g. unused space),
and *silently accepted* when it loads to something else: the number that must be 0.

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
    return [(out / "policy.msgpack").read_bytes(), (out / "episodes.csv").read_text()]


def _pipeline_result(out: Path) -> list[Any]:
    return [*_dataset_result(out / "dataset"), *_gvf_result(out / "gvf"), *_policy_result(out / "policy")]


_TINY_PROFILE = (
    "from cfpred.experiments.pipeline import PipelineProfile, run_pipeline; import sys; "
    "run_pipeline(sys.argv[1], PipelineProfile(runs=4, gvf_steps=30, policy_steps=300, eval_states=2, "
    "eval_rollouts=1, eval_horizon=5, policy_eval_interval=300, agent={'learning_starts': 100, "
    "'batch_size': 32, 'buffer_size': 2000}, prior_data=True, parallel=False), 0)"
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


def _same(a: list[Any], b: list[Any]) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and x.shape == y.shape and np.array_equal(x, y, equal_nan=True)):
                return False
        elif x != y:
            return False
    return True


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
        identical += _same(job.result(out), expected)
        shutil.rmtree(out, ignore_errors=True)
    return {"job": job.name, "trials": trials, "resumed": resumed, "identical": identical, "seconds": duration}


def damage_trials(
    kind: str, original: Path, target: Path, loader: Callable[[Path], Any], work: Path, trials: int, seed: int
) -> dict[str, Any]:
    """``trials`` copies of ``original`` with one random byte of ``target`` (relative to it) inverted, loaded."""
    from cfpred.data import DatasetError
    from cfpred.gvf import GVFModelError

    expected = loader(original)
    size = (original / target).stat().st_size
    rng = stream_rng(seed, f"damage-{kind}")
    detected = harmless = silent = 0
    for trial in range(trials):
        copy = work / f"{kind}-damaged-{trial}"
        shutil.copytree(original, copy)
        data = bytearray((copy / target).read_bytes())
        offset = int(rng.integers(size))
        data[offset] ^= 0xFF
        (copy / target).write_bytes(bytes(data))
        try:
            loaded = loader(copy)
        except (DatasetError, GVFModelError):
            detected += 1
        else:
            if _same(loaded, expected):
                harmless += 1
            else:
                silent += 1
        shutil.rmtree(copy)
    return {"kind": kind, "trials": trials, "detected": detected, "harmless": harmless, "silently accepted": silent}


def run_faults(
    work: Path, kills: int = 20, damages: int = 50, seed: int = 0, jobs: tuple[str, ...] = tuple(JOBS)
) -> dict[str, list[dict[str, Any]]]:
    """The kill trials of ``jobs`` and the dataset's and the model's damage trials, in ``work`` (emptied
    first). ``collect`` and ``train-gvf`` always run, uninterrupted at least: the others read their outputs.

    Raises:
        ValueError: an unknown job.
    """
    unknown = sorted(set(jobs) - set(JOBS))
    if unknown:
        raise ValueError(f"unknown jobs {unknown}; choose from {', '.join(JOBS)}")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    inputs = {"dataset": work / "collect-uninterrupted", "gvf": work / "train-gvf-uninterrupted"}
    needed = ("collect", "train-gvf")
    order = (*needed, *(name for name in JOBS if name in jobs and name not in needed))
    killed = [kill_trials(JOBS[name], work, inputs, kills if name in jobs else 0, seed) for name in order]
    killed = [row for row in killed if row["job"] in jobs]
    damaged = [
        damage_trials("dataset", inputs["dataset"], Path("data/main_data.hdf5"), _dataset_result, work, damages, seed),
        damage_trials("GVF model", inputs["gvf"], Path("model.pt"), _gvf_result, work, damages, seed),
    ]
    return {"kills": killed, "damage": damaged}


def report(figures: dict[str, list[dict[str, Any]]]) -> str:
    """The two tables."""
    kills = format_table(
        ["job", "kill -9 trials", "resumed to the end", "identical to uninterrupted", "uninterrupted (s)"],
        [[r["job"], r["trials"], r["resumed"], r["identical"], round(r["seconds"], 1)] for r in figures["kills"]],
    )
    damage = format_table(
        ["damaged", "one-byte damages", "detected", "harmless (loads the original)", "silently accepted"],
        [[r["kind"], r["trials"], r["detected"], r["harmless"], r["silently accepted"]] for r in figures["damage"]],
    )
    return f"{kills}\n\n{damage}\n{json.dumps(figures)}"
