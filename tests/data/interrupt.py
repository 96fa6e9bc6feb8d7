"""Interrupting a collection at a chosen episode, as a kill would, for the resume tests."""

from __future__ import annotations

import pytest

from cfpred.data import collection as collect_module


def interrupt_collection_at(monkeypatch: pytest.MonkeyPatch, episode: int) -> None:
    """Makes the collection raise KeyboardInterrupt as it starts its ``episode``-th episode (from 1)."""
    original = collect_module.run_collection_episode
    calls = {"count": 0}

    def interrupted(*args, **kwargs):
        calls["count"] += 1
        if calls["count"] == episode:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(collect_module, "run_collection_episode", interrupted)
