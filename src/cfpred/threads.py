"""Torch's CPU threads matched to the cores this process may run on."""

from __future__ import annotations

import os

import torch


def use_available_cores() -> int:
    """Sets torch's intra-op threads to the cores in this process's affinity mask; returns their number.

    Torch defaults to every core of the machine, so a process pinned with ``taskset -c 0`` would run two
    threads on one core, each waiting for the other.
    """
    threads = max(1, len(os.sched_getaffinity(0)))
    torch.set_num_threads(threads)
    return threads
