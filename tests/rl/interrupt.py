"""Interrupting a training run at a chosen step, as a kill would, for the resume tests."""

from __future__ import annotations

import pytest

from cfpred.rl import train as train_module


def interrupt_training_at(monkeypatch: pytest.MonkeyPatch, step: int) -> None:
    """Makes ``PolicyTrainer._update`` raise KeyboardInterrupt once the run reaches ``step``."""
    original = train_module.PolicyTrainer._update

    def interrupted(self):
        if self.steps == step:
            raise KeyboardInterrupt
        original(self)

    monkeypatch.setattr(train_module.PolicyTrainer, "_update", interrupted)
