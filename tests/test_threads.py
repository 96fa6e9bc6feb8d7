"""Torch and XLA threads follow the process's CPU affinity and the cores other work leaves idle."""

import os
import subprocess
import sys
import time

import pytest
import torch

from cfpred import threads
from cfpred.threads import idle_cores, thread_count, use_available_cores, xla_flags


def test_threads_follow_the_affinity_mask() -> None:
    before, affinity = torch.get_num_threads(), os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(affinity)})
        assert use_available_cores() == 1 and torch.get_num_threads() == 1
    finally:
        os.sched_setaffinity(0, affinity)
        torch.set_num_threads(before)


def test_xla_flags_name_the_thread_count() -> None:
    assert xla_flags(1) == "--xla_cpu_multi_thread_eigen=false"
    assert xla_flags(2) == ""


def test_xla_flags_are_set_before_jax_starts() -> None:
    """In a fresh process (JAX not imported yet), a run pinned to one core gets one XLA thread."""
    import subprocess
    import sys

    script = (
        "import os; os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
        "from cfpred.threads import use_available_cores; use_available_cores(); print(os.environ['XLA_FLAGS'])"
    )
    environment = {**os.environ, "XLA_FLAGS": "--xla_dump_to=/tmp/x --xla_cpu_multi_thread_eigen=true"}
    printed = subprocess.run(
        [sys.executable, "-c", script], env=environment, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert printed == "--xla_dump_to=/tmp/x --xla_cpu_multi_thread_eigen=false"


def test_processes_claim_distinct_cores_and_a_surplus_one_runs_unpinned(tmp_path) -> None:
    """Each process that claims a core holds it while it lives; with every core held, the next gets None."""
    import subprocess
    import sys

    cores = len(os.sched_getaffinity(0))
    script = (
        "import os, sys, time\n"
        "from cfpred.threads import claim_core\n"
        f"core = claim_core({str(tmp_path)!r})\n"
        "print(core, sorted(os.sched_getaffinity(0)), flush=True)\n"
        "time.sleep(3)\n"
    )
    processes = [
        subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True) for _ in range(cores + 1)
    ]
    lines = [process.communicate(timeout=60)[0].split(" ", 1) for process in processes]
    claimed = sorted(int(core) for core, _ in lines if core != "None")
    assert claimed == sorted(os.sched_getaffinity(0))
    assert [core for core, _ in lines].count("None") == 1
    for core, affinity in lines:
        if core != "None":
            assert affinity.strip() == f"[{core}]"


def test_a_thread_per_core_that_other_work_leaves_idle(monkeypatch: pytest.MonkeyPatch) -> None:
    """Four cores in the mask, core 1 busy 90 % of the sample and core 3 busy 40 %: three threads."""
    samples = iter([{core: (0, 0) for core in range(4)}, {0: (10, 100), 1: (90, 100), 2: (0, 100), 3: (40, 100)}])
    monkeypatch.setattr(threads, "_core_times", lambda: next(samples))
    monkeypatch.setattr(threads.os, "sched_getaffinity", lambda _: {0, 1, 2, 3})
    monkeypatch.setattr(threads.time, "sleep", lambda _: None)
    monkeypatch.delenv(threads.THREADS_VARIABLE, raising=False)
    assert thread_count() == 3


def test_a_spinning_process_makes_its_core_busy() -> None:
    core = min(os.sched_getaffinity(0))
    spinner = subprocess.Popen(["taskset", "-c", str(core), sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)  # under way
        assert idle_cores({core}, seconds=0.5) == set()
    finally:
        spinner.kill()
        spinner.wait()


def test_the_variable_sets_the_count_and_a_bad_one_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(threads.THREADS_VARIABLE, "3")
    assert thread_count() == 3
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(threads.THREADS_VARIABLE, bad)
        with pytest.raises(ValueError, match="CFPRED_THREADS"):
            thread_count()


def test_a_claim_takes_an_idle_core_before_a_busy_one(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    """Core 0 busy with other work, core 1 idle: the claim pins to core 1, then the next to core 0."""
    samples = iter([{0: (0, 0), 1: (0, 0)}, {0: (90, 100), 1: (5, 100)}] * 2)
    pinned: list[set[int]] = []
    monkeypatch.setattr(threads, "_core_times", lambda: next(samples))
    monkeypatch.setattr(threads.os, "sched_getaffinity", lambda _: {0, 1})
    monkeypatch.setattr(threads.os, "sched_setaffinity", lambda _, cores: pinned.append(set(cores)))
    monkeypatch.setattr(threads.time, "sleep", lambda _: None)
    try:
        assert threads.claim_core(tmp_path) == 1
        assert threads.claim_core(tmp_path) == 0  # this process holds core 1's lock now
    finally:
        threads.release_core(0)
        threads.release_core(1)
    assert pinned == [{1}, {0}]
