"""CPU threads of torch and XLA matched to the cores this process may run on."""

from __future__ import annotations

import os
import sys

import torch


def xla_flags(threads: int) -> str:
    """XLA's CPU flags for ``threads`` intra-op threads (Eigen's own thread pool off for one thread)."""
    flags = [f"intra_op_parallelism_threads={threads}"]
    if threads == 1:
        flags.insert(0, "--xla_cpu_multi_thread_eigen=false")
    return " ".join(flags)


def use_available_cores() -> int:
    """Sets torch's intra-op threads, and XLA's if JAX is not imported yet, to the cores in this process's
    affinity mask; returns their number.

    Torch and XLA default to every core of the machine, so a process pinned with ``taskset -c 0`` would run
    two threads on one core, each waiting for the other. XLA reads its flags once, when JAX first starts a
    CPU client: this must run before that, as the ``cfpred`` command does before any subcommand imports JAX.
    """
    threads = max(1, len(os.sched_getaffinity(0)))
    torch.set_num_threads(threads)
    if "jax" not in sys.modules:
        inherited = " ".join(flag for flag in os.environ.get("XLA_FLAGS", "").split()
                             if "multi_thread_eigen" not in flag and "intra_op_parallelism" not in flag)
        os.environ["XLA_FLAGS"] = f"{inherited} {xla_flags(threads)}".strip()
    return threads
