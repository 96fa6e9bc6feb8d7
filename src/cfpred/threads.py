"""CPU threads of torch and XLA matched to the cores this process may run on and other work leaves idle."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import IO

import torch


def xla_flags(threads: int) -> str:
    """XLA's CPU flags for ``threads`` cores: Eigen's thread pool off for one core, else none.

    XLA sizes its own thread pool from the process's CPU affinity, so a process under ``taskset -c 0``
    already gets one pool thread; Eigen's intra-op pool is the part that the flag turns off.
    """
    return "--xla_cpu_multi_thread_eigen=false" if threads == 1 else ""


THREADS_VARIABLE = "CFPRED_THREADS"
"""The environment variable that sets the thread count outright (a positive integer), over
:func:`idle_cores`' choice: for a machine whose other work starts later, or to measure."""
BUSY_SHARE = 0.5
"""A core is busy when other work used more than this share of it over the sample."""
SAMPLE_SECONDS = 0.2
"""How long :func:`idle_cores` watches the cores."""


def _core_times() -> dict[int, tuple[int, int]]:
    """Each core's (busy, total) clock ticks since boot, from ``/proc/stat``; empty where there is none."""
    try:
        lines = Path("/proc/stat").read_text().splitlines()
    except OSError:
        return {}
    times = {}
    for line in lines:
        name, *fields = line.split()
        if name.startswith("cpu") and name != "cpu":
            ticks = [int(value) for value in fields[:8]]  # user nice system idle iowait irq softirq steal
            times[int(name[3:])] = (sum(ticks) - ticks[3] - ticks[4], sum(ticks))
    return times


def idle_cores(cores: set[int], seconds: float = SAMPLE_SECONDS) -> set[int]:
    """The cores of ``cores`` that other work leaves idle: busy at most :data:`BUSY_SHARE` of ``seconds``
    (this process sleeps meanwhile, so only the others count). All of them where the system does not say
    (no ``/proc/stat``)."""
    before = _core_times()
    if not before:
        return set(cores)
    time.sleep(seconds)
    after = _core_times()
    idle = set()
    for core in cores:
        if core in before and core in after:
            busy, total = (now - then for now, then in zip(after[core], before[core]))
            if total <= 0 or busy / total <= BUSY_SHARE:
                idle.add(core)
    return idle


def thread_count() -> int:
    """The threads for torch and XLA: :data:`THREADS_VARIABLE` when set, else the idle cores of this
    process's affinity mask (at least one).

    One thread per idle core, not per core: beside a busy process, two threads on two cores wait for each
    other at every parallel region and run 6 to 10 times slower than one (``cfpred bench cores``).

    Raises:
        ValueError: :data:`THREADS_VARIABLE` is set to something other than a positive integer.
    """
    given = os.environ.get(THREADS_VARIABLE)
    if given is not None:
        if not given.isdigit() or int(given) < 1:
            raise ValueError(f"{THREADS_VARIABLE}={given!r}: give a positive number of threads, or unset it")
        return int(given)
    cores = set(os.sched_getaffinity(0))
    return max(1, len(idle_cores(cores))) if len(cores) > 1 else 1


def use_available_cores() -> int:
    """Sets torch's intra-op threads, and XLA's if JAX is not imported yet, to :func:`thread_count`;
    returns it.

    Torch and XLA default to every core of the machine, so a process pinned with ``taskset -c 0`` would run
    two threads on one core, each waiting for the other. XLA reads its flags once, when JAX first starts a
    CPU client: this must run before that, as the ``cfpred`` command does before any subcommand imports JAX.
    """
    threads = thread_count()
    torch.set_num_threads(threads)
    if "jax" not in sys.modules:
        inherited = [flag for flag in os.environ.get("XLA_FLAGS", "").split() if "multi_thread_eigen" not in flag]
        os.environ["XLA_FLAGS"] = " ".join([*inherited, xla_flags(threads)]).strip()
    return threads


_CLAIMS: dict[int, IO[str]] = {}
"""The open lock files of :func:`claim_core` by core: closing one ends its claim."""


def claim_core(lock_dir: Path | None = None) -> int | None:
    """Pins this process to a core of its affinity that no other cfpred process has claimed, an idle one
    (:func:`idle_cores`) before a busy one, and returns it (None, unpinned, when every core is taken).

    Idle first because a process pinned beside other work shares that core: a Ray actor (which Ray runs
    at niceness 15) pinned to a core busy with another run gets a few per cent of it and stops answering.

    The claim is an exclusive ``flock`` on ``lock_dir/cfpred-core-N.lock`` (default: the system's temporary
    directory), held until :func:`release_core` or until the process exits, however it exits. Ray gives a
    task one CPU to count but does not pin it; pinned to one core, torch and XLA run one thread each (call
    :func:`use_available_cores` next), so runs side by side do not slow each other down.
    """
    import fcntl
    import tempfile

    directory = Path(lock_dir or tempfile.gettempdir())
    cores = set(os.sched_getaffinity(0))
    idle = idle_cores(cores) if len(cores) > 1 else cores
    for core in sorted(cores, key=lambda core: (core not in idle, core)):
        handle = open(directory / f"cfpred-core-{core}.lock", "w")  # noqa: SIM115 (held for the process's life)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _CLAIMS[core] = handle
        os.sched_setaffinity(0, {core})
        return core
    return None


def release_core(core: int) -> None:
    """Ends this process's claim of ``core`` (:func:`claim_core`), so that a later claim, by this process
    or another, may take it; the affinity is the caller's to give back."""
    handle = _CLAIMS.pop(core, None)
    if handle is not None:
        handle.close()
