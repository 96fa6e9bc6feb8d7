"""Ctrl+\\ as the operator's success key on a robot: a success the classifier pair missed.

The review of the pair's calls (``--review-success``) corrects the successes the pair calls wrongly; a peg
inserted that the pair does not call would run on to the time limit as a failure. With ``--success-key``
the operator who sees the peg in presses Ctrl+\\ (the terminal's SIGQUIT, which no prompt of cfpred reads:
the terminal stays free for the grasp and review questions): the real robot's env ends the episode in
success at its next step, and the image goes into the pair's operator labels as a success
(:mod:`cfpred.robot.labels`). While a :class:`SuccessKey` is entered, SIGQUIT only marks a press (Python's
default for it would end the process with a core dump); :func:`success_key_pressed` takes it.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType, TracebackType
from typing import Any, Self

SUCCESS_MESSAGE = "success key: this episode ends in success at its next step"
"""What a press prints (to stderr)."""

_ENTERED: list[SuccessKey] = []
"""The success keys entered in this process, innermost last."""


class SuccessKey:
    """While entered, SIGQUIT (Ctrl+\\) marks a press instead of ending the process. Outside the main thread
    (where Python delivers no signals) it only nests.

    Use::

        with SuccessKey():
            run_the_robot_job()  # the cell's missed_success() takes the press (success_key_pressed)
    """

    def __init__(self) -> None:
        self.pressed = False
        self._previous: Any = None
        self._installed = False

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGQUIT, self._on_press)
            self._installed = True
        _ENTERED.append(self)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        _ENTERED.remove(self)
        if self._installed:
            signal.signal(signal.SIGQUIT, self._previous)
            self._installed = False

    def _on_press(self, signum: int, frame: FrameType | None) -> None:
        self.pressed = True
        # A print, not a log record: logging takes a lock that the interrupted code may hold.
        print(SUCCESS_MESSAGE, file=sys.stderr, flush=True)


def success_key_pressed() -> bool:
    """Whether the operator pressed the success key since the last call (a press is taken once); False
    outside a :class:`SuccessKey`."""
    pressed = any(key.pressed for key in _ENTERED)
    for key in _ENTERED:
        key.pressed = False
    return pressed
