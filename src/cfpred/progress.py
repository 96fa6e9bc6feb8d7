"""Progress of long jobs as log lines: what finished, how many of how many, and about how long is left.

A line per finished unit (a trial, a scenario, a Ray run), not a bar, so that it reads the same in a
terminal, a log file and Ray's driver output. The estimate is the time per finished unit in this process so
far (units that run side by side finish more often) times the units left.
"""

from __future__ import annotations

import logging
import time


def duration_text(seconds: float) -> str:
    """``"45 s"``, ``"12 min"`` or ``"3.4 h"``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """Counts the finished units of a job of ``total`` (``already`` of them finished before this process
    started) and logs a line at each.

    Args:
        logger: Where the lines go (at INFO).
        total: The job's units.
        unit: Their name, plural (``"runs"``).
        already: Units finished before (a resumed job); they do not count in the estimate.
    """

    def __init__(self, logger: logging.Logger, total: int, unit: str, already: int = 0) -> None:
        self.logger, self.total, self.unit = logger, total, unit
        self.finished = self._before = already
        self._started = time.perf_counter()

    def seconds_left(self) -> float | None:
        """The estimate, or None before a unit has finished in this process."""
        timed = self.finished - self._before
        if timed == 0:
            return None
        return (time.perf_counter() - self._started) / timed * (self.total - self.finished)

    def step(self, what: str) -> None:
        """One more unit finished: logs ``what`` with the count and the time left."""
        self.finished += 1
        left = self.seconds_left()
        estimate = f"; about {duration_text(left)} left" if left is not None and self.finished < self.total else ""
        self.logger.info("%s (%d of %d %s%s)", what, self.finished, self.total, self.unit, estimate)
