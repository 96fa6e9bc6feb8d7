"""A Franka Panda as a :class:`~cfpred.robot.driver.RobotDriver`, on ``franky-control`` (``pip install cfpred[robot]``).

franky runs libfranka's 1 kHz loop in its own thread; this driver hands it one joint-velocity target per
control period (a :class:`franky.JointVelocityMotion` held a little longer than the period, so that the
next one replaces it before it ends and the arm never stops between two policy steps), keeps the period
against a monotonic clock, and reads F_t from ``tau_ext_hat_filtered``. A libfranka reflex
(``franky.ControlException``) becomes :class:`~cfpred.robot.driver.RobotFault`, cleared by
:meth:`FrankaPanda.recover` (``recover_from_errors``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from cfpred.robot.driver import RobotFault, RobotReading
from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS
from cfpred.sim.world import CONTROL_DT

HOLD_MARGIN = 2.0
"""A velocity target is held for this many control periods, so that a late next command does not stop the arm."""
REFLEX_FACTOR = 2.0
"""libfranka's collision thresholds are this many times the safety monitor's, so that the monitor stops first."""
DEFAULT_COLLISION_TORQUES = tuple(REFLEX_FACTOR * threshold for threshold in DEFAULT_TORQUE_THRESHOLDS)
"""libfranka's collision thresholds (Nm) under the safety monitor's default thresholds."""
RESET_DYNAMICS = 0.1
"""franky's relative dynamics factor for reset moves: a tenth of Franka's velocity, acceleration and jerk."""


def import_franky() -> ModuleType:
    """The ``franky`` module, or a clear error saying how to install it."""
    try:
        import franky
    except ImportError as error:
        raise ImportError(
            "the Franka driver needs franky-control: pip install 'cfpred[robot]' (not beside pylibfranka, "
            "which cannot be imported in the same process)"
        ) from error
    return franky


class FrankaPanda:
    """The real arm.

    Args:
        host: The robot's FCI address (hostname or IP).
        collision_torques: libfranka's collision thresholds (Nm per joint): above them the robot's own reflex
            stops it; cfpred's :class:`~cfpred.robot.safety.SafetyMonitor` stops earlier, on its thresholds.
        franky_module: The ``franky`` module (a stand-in in tests); imported when None.

    Raises:
        ImportError: franky-control is not installed.
        RobotFault: no robot answers at ``host``, or it refuses commands.
        clock: Monotonic seconds (``time.monotonic``); a stand-in in tests.
        sleep: Sleeps the given seconds (``time.sleep``); a stand-in in tests.
    """

    def __init__(
        self,
        host: str,
        collision_torques: tuple[float, ...] = DEFAULT_COLLISION_TORQUES,
        franky_module: ModuleType | Any | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self._franky = import_franky() if franky_module is None else franky_module
        try:
            self._robot = self._franky.Robot(host)
            self._robot.set_collision_behavior(list(collision_torques), [60.0] * 6)
        except (self._franky.NetworkException, self._franky.CommandException) as error:
            message = f"no Franka takes commands at {host}: {error} (is FCI activated in Desk, are the brakes open?)"
            raise RobotFault(message) from error
        self._clock, self._sleep = clock, sleep
        self._next_tick: float | None = None
        self.overruns = 0
        """Periods that ended late (the policy or the camera took longer than a period)."""
        self.elapsed = 0.0
        """Robot time spent so far (s): the clock's time inside commands, moves and stops, as the simulated
        driver counts it (a resumed run sets it to where its log stopped)."""

    @property
    def control_period(self) -> float:
        """The control period: 1/30 s."""
        return CONTROL_DT

    def read(self) -> RobotReading:
        """The robot's state: q, dq, tau_ext_hat_filtered and O_T_EE."""
        state = self._robot.state
        return RobotReading(
            joints=np.asarray(state.q, dtype=np.float64).reshape(7),
            joint_velocities=np.asarray(state.dq, dtype=np.float64).reshape(7),
            external_torques=np.asarray(state.tau_ext_hat_filtered, dtype=np.float64).reshape(7),
            ee_pose=np.asarray(state.O_T_EE.matrix, dtype=np.float64).reshape(4, 4),
        )

    def command_joint_velocities(self, velocities: np.ndarray) -> RobotReading:
        """Sends ``velocities`` (rad/s), waits for the end of this control period, returns the state then.

        Raises:
            RobotFault: libfranka stopped the robot (a reflex or a communication error).
        """
        franky = self._franky
        hold = franky.Duration(round(HOLD_MARGIN * CONTROL_DT * 1000))
        start = self._clock()
        try:
            motion = franky.JointVelocityMotion(np.asarray(velocities, dtype=np.float64), hold)
            self._robot.move(motion, asynchronous=True)
            self._keep_period()
            self._robot.poll_motion()  # raises what went wrong in libfranka's loop meanwhile
        except franky.ControlException as error:
            self._next_tick = None
            raise RobotFault(f"the robot stopped: {error}") from error
        finally:
            self.elapsed += self._clock() - start
        return self.read()

    def _keep_period(self) -> None:
        """Sleeps until the end of the current period; a period that ended late starts the schedule again."""
        now = self._clock()
        if self._next_tick is None or now > self._next_tick + CONTROL_DT:
            if self._next_tick is not None:
                self.overruns += 1
            self._next_tick = now + CONTROL_DT
        self._sleep(max(0.0, self._next_tick - now))
        self._next_tick += CONTROL_DT

    def move_to_joints(self, joints: np.ndarray) -> RobotReading:
        """A synchronous joint move at :data:`RESET_DYNAMICS`.

        Raises:
            RobotFault: the move was stopped by a reflex.
        """
        franky = self._franky
        start = self._clock()
        try:
            self._robot.move(
                franky.JointMotion(np.asarray(joints, dtype=np.float64), relative_dynamics_factor=RESET_DYNAMICS)
            )
        except franky.ControlException as error:
            raise RobotFault(f"the reset move stopped: {error}") from error
        finally:
            self._next_tick = None
            self.elapsed += self._clock() - start
        return self.read()

    def stop(self) -> RobotReading:
        """Stops any motion."""
        self._robot.stop()
        self._next_tick = None
        return self.read()

    def recover(self) -> bool:
        """libfranka's automatic error recovery."""
        return bool(self._robot.recover_from_errors())

    def close(self) -> None:
        """Stops the arm."""
        self._robot.stop()
