"""The time a protocol run's offline stages took, for the paper's timeline (Sec. V-B beside Fig. 6: "about
13.2 hrs which contains 4.5 hrs offline and 8.7 hrs online training"; "40K offline samples by 400 runs which
took 0.5 hr including the human teaching time").

Each stage's time is summed over the calls that worked on it, so an interrupted stage's parts add up and a
finished stage that a rerun skips adds nothing. Robot time is the arm's (the workcell's simulated clock,
the control periods and reset moves; a real arm's wall clock); compute time is this machine's wall clock.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Literal

from cfpred.files import write_json

TIMELINE_FILE = "timeline.json"
"""Where a protocol run keeps its stage times (in its directory)."""
Clock = Literal["robot_seconds", "compute_seconds"]


class StageTimes:
    """The robot and compute seconds of each stage of one protocol run, kept in ``directory/timeline.json``.

    Args:
        directory: The protocol run's directory.

    Raises:
        ValueError: the file is not a timeline this class wrote (damaged or edited).
    """

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / TIMELINE_FILE
        self.seconds: dict[str, dict[str, float]] = {"robot_seconds": {}, "compute_seconds": {}}
        if self.path.is_file():
            try:
                stored = json.loads(self.path.read_text())
            except json.JSONDecodeError as problem:
                raise ValueError(
                    f"{self.path} is not valid JSON ({problem}): remove it to start the timeline again"
                ) from problem
            if not isinstance(stored, dict) or set(stored) != set(self.seconds):
                raise ValueError(f"{self.path} holds {sorted(stored)}, not {sorted(self.seconds)}: it was edited")
            self.seconds = stored

    def add(self, clock: Clock, stage: str, seconds: float) -> None:
        """Adds ``seconds`` of ``clock`` to ``stage`` and saves the file."""
        if not seconds >= 0:
            raise ValueError(f"a stage's time must be >= 0 s, got {seconds} for {stage}")
        self.seconds[clock][stage] = round(self.seconds[clock].get(stage, 0.0) + seconds, 3)
        write_json(self.path, self.seconds)

    @contextlib.contextmanager
    def compute(self, stage: str, done: bool) -> Iterator[None]:
        """Times the block as ``stage``'s compute, unless ``done`` (the stage finished in an earlier call);
        the time is kept when the block raises too (an interrupted stage resumes where it stopped)."""
        if done:
            yield
            return
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add("compute_seconds", stage, time.perf_counter() - start)

    def hours(self, clock: Clock) -> dict[str, float]:
        """Each stage's time on ``clock``, in hours."""
        return {stage: round(seconds / 3600, 3) for stage, seconds in self.seconds[clock].items()}
