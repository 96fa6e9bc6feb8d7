"""The Franka path's fault suite on franky-sim: faults injected into robot jobs, and what each left behind.

A small offline stage is built once on franky-sim with the Franka driver (a target taught at the workcell's
teaching joints, ``robot collect``, the GVF; the wrist camera is the workcell mirrored at franky-sim's
joints), and the classifier pair on the simulated workcell. Then each trial starts a job as its own
process, injects one fault after a random delay, and resumes the job:

* ``abort``: SIGINT to ``train-policy --robot franka`` (the operator's Ctrl+C, the abort key of
  :mod:`cfpred.robot.abort`);
* ``server killed``: SIGKILL to franky-sim under ``train-policy`` (the robot lost mid-episode), then a new
  server on the same address;
* ``abort while collecting`` and ``server killed while collecting``: the same under ``robot collect``.

The delays fall in control periods, reset moves and the learner's compilation alike. A trial *ends
clearly* when the job exits non-zero with a one-line error and no traceback; the *arm is at rest* (aborts)
when a fresh connection finds it so (:func:`~cfpred.robot.abort.arm_speed` under
:data:`~cfpred.robot.abort.AT_REST`); it *resumes* when the
rerun (``--resume`` for a policy) exits 0 with the whole budget done: episodes up to the last step, each
step counted once, and ``cfpred verify`` passing (a dataset: every episode loaded). Real-time runs are not
bit-for-bit repeatable (franky-sim's physics runs on the wall clock), so nothing here compares bytes.

Every delay comes from the seed. ``cfpred experiment franka-faults`` prints the table.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from cfpred.progress import Progress
from cfpred.seeding import stream_rng
from cfpred.tables import format_table

logger = logging.getLogger(__name__)

FAULTS = ("abort", "server killed", "abort while collecting", "server killed while collecting")
"""The kinds of fault, in the order trials cycle through them."""
DRY_RUN_THRESHOLDS = (60.0, 60.0, 54.0, 54.0, 48.0, 42.0, 36.0)
"""The safety monitor's torque stop on franky-sim (Nm): 3 times libfranka's example thresholds, because
franky-sim reports its motor torques as ``tau_ext`` (up to 20 Nm in free motion)."""
POLICY_STEPS = 300
"""Steps of each trial's ``train-policy`` run."""
COLLECT_RUNS = 4
"""Episodes of the offline stage and of each collection trial."""
DELAY_RANGE = {"train-policy": (20.0, 45.0), "collect": (4.0, 20.0)}
"""Seconds after a job's start within which its fault comes (train-policy compiles its learner first)."""
JOB_TIMEOUT = 600.0
"""Seconds any one job may take."""


@dataclasses.dataclass
class Suite:
    """The suite's working directory, its server and its offline stage."""

    work: Path
    host: str
    server: Any

    @property
    def arm(self) -> list[str]:
        """The options that put a command on franky-sim's arm with the mirrored camera."""
        thresholds = ",".join(f"{t:g}" for t in DRY_RUN_THRESHOLDS)
        return ["--robot", "franka", "--host", self.host, "--camera", "workcell", "--torque-thresholds", thresholds]

    def restart_server(self) -> None:
        """A new franky-sim on the same address, after the old one was killed."""
        from cfpred.robot.franky_sim import start_server

        self.server.stop()
        self.server = start_server(self.work, host=self.host)


def _environment() -> dict[str, str]:
    from cfpred.robot.franka import REALTIME_VARIABLE

    return {**os.environ, REALTIME_VARIABLE: "ignore", "PYTHONUNBUFFERED": "1"}


def _cfpred(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Runs a cfpred command to its end; its prompts (the operator's) are answered with Enter."""
    return subprocess.run(
        [sys.executable, "-m", "cfpred", *args],
        cwd=cwd,
        input="\n" * 1000,
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=JOB_TIMEOUT,
        check=False,
    )


def _require(result: subprocess.CompletedProcess[str], what: str) -> None:
    if result.returncode != 0:
        raise RuntimeError(f"{what} failed ({result.returncode}): {result.stderr[-2000:]}")


def prepare(work: Path) -> Suite:
    """Starts franky-sim and builds the offline stage in ``work`` (emptied first)."""
    import shutil

    from cfpred.robot.franky_sim import start_server
    from cfpred.robot.workcell import SimulatedWorkcell

    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    server = start_server(work)
    suite = Suite(work, server.host, server)
    workcell = SimulatedWorkcell()
    joints = ",".join(f"{q:.6f}" for q in workcell.guide_to_target().joints)
    workcell.close()
    steps = [
        ["robot", "teach", "--robot", "franka", "--host", suite.host, f"--joints={joints}", "--out", "target.json"],
        ["robot", "collect", *suite.arm, "--target", "target.json", "--out", "data", "--runs", str(COLLECT_RUNS)],
        ["train-gvf", "--dataset", "data", "--out", "gvf", "--steps", "20"],
        # The pair learns on the workcell, whose scene the mirrored camera renders: on franky-sim PBVS can stall
        # at the hole's entrance (its seventh joint lags), so its runs may hold no success to learn from.
        ["robot", "teach", "--out", "workcell_target.json"],
        *(["robot", "collect", "--target", "workcell_target.json", "--out", "workcell_data", "--runs", "6"],),
        ["train-success-classifier", "--dataset", "workcell_data", "--out", "cls", "--steps", "20"],
    ]
    try:
        for args in steps:
            _require(_cfpred(args, work), " ".join(args[:2]))
    except BaseException:
        server.stop()
        raise
    return suite


def _job(suite: Suite, kind: str, name: str) -> list[str]:
    if "collecting" in kind:
        return ["robot", "collect", *suite.arm, "--target", "target.json", "--out", name, "--runs", str(COLLECT_RUNS)]
    return [
        *("train-policy", "--gvf", "gvf", *suite.arm, "--target", "target.json", "--success-classifiers", "cls"),
        *("--steps", str(POLICY_STEPS), "--learning-starts", "100", "--grasp-schedule", "0.84", "--out", name),
    ]


def _arm_at_rest(host: str) -> bool:
    """Whether a fresh connection finds the arm at rest (:func:`~cfpred.robot.abort.arm_speed`)."""
    from cfpred.robot.abort import AT_REST, arm_speed
    from cfpred.robot.franka import FrankaPanda

    os.environ.update(_environment())
    driver = FrankaPanda(host)
    try:
        return arm_speed(driver) < AT_REST
    finally:
        driver.close()


def _complete(suite: Suite, kind: str, name: str) -> bool:
    """Whether the resumed job's output holds its whole budget."""
    run = suite.work / name
    if "collecting" in kind:
        from cfpred.data import load_dataset

        return len(set(load_dataset(run).episode_index.tolist())) == COLLECT_RUNS
    from cfpred.rl.run_dir import read_episodes

    steps = [row.step for row in read_episodes(run)]
    verified = _cfpred(["verify", name], suite.work).returncode == 0
    return verified and steps[-1] == POLICY_STEPS and steps == sorted(set(steps))


def _clear(output: str) -> bool:
    """A one-line error and no traceback."""
    lines = [line for line in output.strip().splitlines() if line.startswith("Error:")]
    return "Traceback" not in output and len(lines) == 1


def run_trial(suite: Suite, index: int, kind: str, delay: float) -> dict[str, Any]:
    """One fault: the job started, the fault after ``delay`` seconds, the job resumed."""
    name = f"trial_{index}"
    job = _job(suite, kind, name)
    process = subprocess.Popen(
        [sys.executable, "-m", "cfpred", *job],
        cwd=suite.work,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_environment(),
    )
    try:
        process.wait(delay)
        finished_first = True  # the job ended before its fault: the trial injects nothing
    except subprocess.TimeoutExpired:
        finished_first = False
        if kind.startswith("abort"):
            process.send_signal(signal.SIGINT)
        else:
            suite.server.kill()
    _, errors = process.communicate("\n" * 1000, timeout=JOB_TIMEOUT)
    row: dict[str, Any] = {"trial": index, "fault": kind, "delay_s": round(delay, 1), "exit": process.returncode}
    row["message"] = errors.strip().splitlines()[-1][:160] if errors.strip() else ""
    row["ended_clearly"] = not finished_first and process.returncode != 0 and _clear(errors)
    if kind.startswith("abort"):
        row["arm_at_rest"] = _arm_at_rest(suite.host)
    else:
        suite.restart_server()
    resumed = _cfpred([*job, "--resume"] if job[0] == "train-policy" else job, suite.work)
    row["resumed"] = resumed.returncode == 0 and _complete(suite, kind, name)
    return row


def run_franka_faults(work: Path, trials: int = 24, seed: int = 0) -> list[dict[str, Any]]:
    """``trials`` faults cycling through :data:`FAULTS`, each at a delay drawn from ``seed``."""
    rng = stream_rng(seed, "franka-fault-delays")
    suite = prepare(work)
    rows = []
    progress = Progress(logger, trials, "trials")
    try:
        for index in range(trials):
            kind = FAULTS[index % len(FAULTS)]
            low, high = DELAY_RANGE["collect" if "collecting" in kind else "train-policy"]
            rows.append(run_trial(suite, index, kind, float(rng.uniform(low, high))))
            progress.step(
                f"trial {index + 1} ({kind}): ended clearly {rows[-1]['ended_clearly']}, resumed {rows[-1]['resumed']}"
            )
    finally:
        suite.server.stop()
    return rows


def report(rows: list[dict[str, Any]]) -> str:
    """The trials, then one line of counts per fault."""
    table = format_table(
        ["trial", "fault", "delay (s)", "exit", "ended clearly", "arm at rest", "resumed", "message"],
        [
            [
                r["trial"],
                r["fault"],
                r["delay_s"],
                r["exit"],
                r["ended_clearly"],
                r.get("arm_at_rest", "-"),
                r["resumed"],
                r["message"],
            ]
            for r in rows
        ],
    )
    counts = []
    for kind in FAULTS:
        chosen = [r for r in rows if r["fault"] == kind]
        if chosen:
            clear = sum(r["ended_clearly"] for r in chosen)
            resumed = sum(r["resumed"] for r in chosen)
            line = f"{kind}: {clear} of {len(chosen)} ended clearly, {resumed} of {len(chosen)} resumed"
            if "arm_at_rest" in chosen[0]:
                line += f", {sum(r['arm_at_rest'] for r in chosen)} of {len(chosen)} left the arm at rest"
            counts.append(line)
    return table + "\n" + "\n".join(counts)
