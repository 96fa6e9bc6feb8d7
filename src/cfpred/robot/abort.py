"""Ctrl+C as the operator's abort key on a robot: the arm brought to rest under control, then a clean exit.

A SIGINT that arrived while franky waits in libfranka's loop would raise ``KeyboardInterrupt`` between two
of its calls, where nothing brings the arm to rest and the driver's state is unknown. So, while a robot job
runs inside :class:`AbortKey`, the first Ctrl+C only *asks* to abort: the real robot's env, at its next
``step`` or ``reset``, stops the arm (:meth:`RobotDriver.stop`) and raises :class:`RunAborted`, which the
command line prints as one line; the job then resumes (``--resume``, or a collection run again) from its last
checkpoint. A second Ctrl+C ends the job at once (``KeyboardInterrupt``), as an operator who sees the first
one come to nothing would expect.
"""

from __future__ import annotations

import signal
import time
from types import FrameType
from typing import Any, ClassVar

import numpy as np

from cfpred.robot.driver import RobotFault
from cfpred.robot.keys import OperatorKey


class RunAborted(RuntimeError):
    """The operator aborted a robot job with Ctrl+C; the arm is at rest."""


AT_REST = 0.02
"""The largest joint speed (rad/s) of an arm at rest (:func:`arm_speed`)."""
REST_READINGS = 20
"""Readings, 1 ms apart, over which :func:`arm_speed` averages the joint velocities."""
REST_STOPS = 30
"""How many stops (control periods on the simulated driver, where one period of zero velocity can leave
0.03 rad/s; franky's stop motion needs one) the abort waits for the arm to come to rest."""

ABORT_MESSAGE = "abort: the arm stops at the end of this control period (Ctrl+C again ends at once)"
"""What the first Ctrl+C prints (to stderr)."""


class AbortKey(OperatorKey):
    """While entered, the first SIGINT marks an abort as requested instead of raising; the second raises
    ``KeyboardInterrupt``. Outside the main thread (where Python delivers no signals) it only nests.

    Use::

        with AbortKey():
            run_the_robot_job()  # PegInHoleRealEnv calls check_abort(driver) at every step and reset
    """

    signum = signal.SIGINT
    message = ABORT_MESSAGE
    entered: ClassVar[list[OperatorKey]] = []

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        super()._on_signal(signum, frame)


def arm_speed(driver: Any) -> float:
    """The arm's largest joint speed (rad/s), each joint's velocity averaged over :data:`REST_READINGS`
    readings 1 ms apart: franky-sim's seventh joint, standing still, reads +-0.077 rad/s in turn from one
    1 kHz state to the next (its position within 1.6 mrad), which a single reading would take for motion."""
    readings = []
    for _ in range(REST_READINGS):
        readings.append(driver.read().joint_velocities)
        time.sleep(0.001)
    return float(np.max(np.abs(np.mean(readings, axis=0))))


def check_abort(driver: Any) -> None:
    """Once Ctrl+C was pressed inside an :class:`AbortKey`: brings the arm to rest (``driver.stop()`` until
    :func:`arm_speed` is under :data:`AT_REST`) and raises :class:`RunAborted`; otherwise returns at once.

    Args:
        driver: The :class:`~cfpred.robot.driver.RobotDriver` of the arm.

    Raises:
        RunAborted: the operator asked to abort.
        RobotFault: the arm could not be stopped under control (a reflex stopped it already), or is still
            moving after :data:`REST_STOPS` stops.
    """
    if not any(key.requested for key in AbortKey.entered):
        return
    for _ in range(REST_STOPS):
        driver.stop()
        speed = arm_speed(driver)
        if speed < AT_REST:
            raise RunAborted("aborted by the operator (Ctrl+C): the arm is at rest")
    raise RobotFault(f"aborted by the operator (Ctrl+C), but the arm still moves at {speed:.3f} rad/s: check it")
