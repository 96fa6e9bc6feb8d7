"""Torch threads follow the process's CPU affinity."""

import os

import torch

from cfpred.threads import use_available_cores


def test_threads_follow_the_affinity_mask() -> None:
    before, affinity = torch.get_num_threads(), os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(affinity)})
        assert use_available_cores() == 1 and torch.get_num_threads() == 1
        os.sched_setaffinity(0, affinity)
        assert use_available_cores() == len(affinity) == torch.get_num_threads()
    finally:
        os.sched_setaffinity(0, affinity)
        torch.set_num_threads(before)
