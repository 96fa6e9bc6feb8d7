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
from typing import ClassVar

from cfpred.robot.keys import OperatorKey

SUCCESS_MESSAGE = "success key: this episode ends in success at its next step"
"""What a press prints (to stderr)."""


class SuccessKey(OperatorKey):
    """While entered, SIGQUIT (Ctrl+\\) marks a press instead of ending the process. Outside the main thread
    (where Python delivers no signals) it only nests.

    Use::

        with SuccessKey():
            run_the_robot_job()  # the cell's missed_success() takes the press (success_key_pressed)
    """

    signum = signal.SIGQUIT
    message = SUCCESS_MESSAGE
    entered: ClassVar[list[OperatorKey]] = []


def success_key_pressed() -> bool:
    """Whether the operator pressed the success key since the last call (a press is taken once); False
    outside a :class:`SuccessKey`."""
    pressed = any(key.requested for key in SuccessKey.entered)
    for key in SuccessKey.entered:
        key.requested = False
    return pressed
