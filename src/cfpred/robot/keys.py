"""The operator's keys on a robot job: a terminal signal that, while a key is entered, marks a request for
the job to take at its next step instead of doing what Python does by default (Ctrl+C's
``KeyboardInterrupt`` between two of franky's calls, Ctrl+\\'s core dump).

:class:`~cfpred.robot.abort.AbortKey` (Ctrl+C) and :class:`~cfpred.robot.success_key.SuccessKey`
(Ctrl+\\) are its kinds; each kind keeps the keys entered in this process, innermost last, so that the env
can ask whether one was pressed without being handed the key.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType, TracebackType
from typing import Any, ClassVar, Self


class OperatorKey:
    """While entered, :attr:`signum` sets :attr:`requested` (and prints :attr:`message`) instead of its default.
    Outside the main thread (where Python delivers no signals) it only nests.

    Subclasses set :attr:`signum`, :attr:`message` and their own :attr:`entered` list.
    """

    signum: ClassVar[int]
    message: ClassVar[str]
    entered: ClassVar[list[OperatorKey]]

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None
        self._installed = False

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(self.signum, self._on_signal)
            self._installed = True
        self.entered.append(self)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.entered.remove(self)
        if self._installed:
            signal.signal(self.signum, self._previous)
            self._installed = False

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True
        # A print, not a log record: logging takes a lock that the interrupted code may hold.
        print(self.message, file=sys.stderr, flush=True)
