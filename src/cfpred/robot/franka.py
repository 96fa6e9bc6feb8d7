"""A Franka Panda as a :class:`~cfpred.robot.driver.RobotDriver`, on ``franky-control`` (``pip install cfpred[robot]``).

franky runs libfranka's 1 kHz loop in its own thread; this driver hands it one joint-velocity target per
control period (a :class:`franky.JointVelocityMotion` held a little longer than the period, so that the
next one replaces it before it ends and the arm never stops between two policy steps), keeps the period
against a monotonic clock, and reads F_t from ``tau_ext_hat_filtered``. A libfranka reflex
(``franky.ControlException``) becomes :class:`~cfpred.robot.driver.RobotFault`, cleared by
:meth:`FrankaPanda.recover` (``recover_from_errors``).

Two rules of franky shape the driver (both seen against franky-sim, ``tests/robot/test_franka_sim.py``):

* The type of motion cannot change while a motion runs (``InvalidMotionTypeException``), and
  ``Robot.stop()`` preempts the control loop with a ``ControlException`` that franky keeps and raises at the
  next ``move``. So every stop, and every joint move after velocity commands, first brings the velocity
  motion to rest with ``JointVelocityStopMotion`` and waits for its loop to end (:meth:`FrankaPanda.stop`).
* ``recover_from_errors`` raises ``CommandException`` while the user stop is engaged: the driver reports
  that as "cannot move" (False), the env as a message to the operator.
* Once the robot's connection is gone, reading the state, stopping and moving raise ``RuntimeError("Net
  Exception")`` (libfranka's TCP layer, Poco, throws ``Poco::Net::NetException``, which franky does not
  map): the driver reports it as :class:`~cfpred.robot.driver.RobotFault` with the rest of the lost
  connections (messages that begin with :data:`LOST_CONNECTION`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from cfpred.robot.driver import RobotFault, RobotReading
from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS
from cfpred.sim.kinematics import PandaKinematics
from cfpred.sim.scene import SceneConfig
from cfpred.sim.world import CONTROL_DT

logger = logging.getLogger(__name__)

HOLD_MARGIN = 2.0
"""A velocity target is held for this many control periods, so that a late next command does not stop the arm."""
REFLEX_FACTOR = 2.0
"""libfranka's collision thresholds are this many times the safety monitor's, so that the monitor stops first."""
DEFAULT_COLLISION_TORQUES = tuple(REFLEX_FACTOR * threshold for threshold in DEFAULT_TORQUE_THRESHOLDS)
"""libfranka's collision thresholds (Nm) under the safety monitor's default thresholds."""
COLLISION_FORCES = (60.0,) * 6
"""libfranka's Cartesian collision thresholds (N, Nm): above the torque stop's, which decides."""
RESET_DYNAMICS = 0.1
"""franky's relative dynamics factor for reset moves: a tenth of Franka's velocity, acceleration and jerk."""
MOTION_TIMEOUT = 60.0
"""Seconds a reset move or a stop may run before the driver takes it as stalled. At :data:`RESET_DYNAMICS` the
Panda's longest joint range, joint 1's 5.8 rad at a tenth of its 2.175 rad/s (Franka's robot and interface
specifications), takes about 27 s."""
EE_POSE_TOLERANCE = 0.005
"""How far (m) the robot's ``O_T_EE`` may lie from cfpred's Panda-with-Hand kinematics at the same joints."""
TARE_READINGS = 10
"""Readings averaged at rest to tare the torque estimate."""
LOST_CONNECTION = "the connection to the robot is lost"
"""How a :class:`RobotFault` of a dropped connection begins."""
REALTIME_VARIABLE = "CFPRED_FRANKA_REALTIME"
"""Environment variable: ``ignore`` connects without a real-time kernel (a dry run on franky-sim), nothing else
does."""


@dataclasses.dataclass(frozen=True)
class Payload:
    """What the arm carries beyond the Franka Hand that Desk knows of (libfranka's ``setLoad``).

    The default is the simulated scene's peg (:class:`cfpred.sim.scene.SceneConfig`'s ``peg_mass``) held at
    the fingertips (the hand's TCP, 0.1034 m from the flange); on an arm, weigh the peg and the camera mount.

    Attributes:
        mass: kg.
        centre_of_mass: From the flange, in the flange frame (m).
        inertia: About the centre of mass, column-major 3x3 (kg m^2).
    """

    mass: float = SceneConfig.peg_mass
    centre_of_mass: tuple[float, float, float] = (0.0, 0.0, 0.1034)
    inertia: tuple[float, ...] = (1e-5, 0.0, 0.0, 0.0, 1e-5, 0.0, 0.0, 0.0, 1e-5)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and 0 <= self.mass <= 3.0):
            raise ValueError(f"a payload's mass must lie in [0, 3] kg (the Panda's payload), got {self.mass!r}")
        if len(self.centre_of_mass) != 3 or len(self.inertia) != 9:
            raise ValueError("a payload's centre of mass has 3 numbers and its inertia 9 (column-major)")
        if not np.all(np.isfinite(np.r_[self.centre_of_mass, self.inertia])):
            raise ValueError("a payload's centre of mass and inertia must be finite")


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


def realtime_config(franky: Any) -> Any:
    """franky's ``RealtimeConfig``: ``Enforce`` unless :data:`REALTIME_VARIABLE` says ``ignore``.

    Raises:
        ValueError: the variable holds anything else.
    """
    value = os.environ.get(REALTIME_VARIABLE, "enforce").strip().lower()
    if value not in ("enforce", "ignore"):
        raise ValueError(f"${REALTIME_VARIABLE} must be 'enforce' or 'ignore', got {value!r}")
    return franky.RealtimeConfig.Ignore if value == "ignore" else franky.RealtimeConfig.Enforce


def demote_realtime_threads() -> None:
    """Puts every thread of this process that runs under a real-time policy back under the normal one.

    libfranka raises its threads (the caller's at connection, the control loop's) to SCHED_FIFO 99 whenever
    the process may, also under ``RealtimeConfig.Ignore``; without a real-time kernel, its busy wait for
    the next robot state then starves whatever shares the core (franky-sim's server, seen here: clients
    spinning at 90 % of a core while the server, on the same core, got about 5 %).
    """
    for tid in os.listdir("/proc/self/task"):
        try:
            if os.sched_getscheduler(int(tid)) in (os.SCHED_FIFO, os.SCHED_RR):
                os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except (ProcessLookupError, PermissionError):
            continue  # the thread ended meanwhile


def _connection_error(franky: Any, host: str, error: Exception) -> RobotFault:
    """A one-line :class:`RobotFault` that says what to check for each of franky's connection errors."""
    if isinstance(error, franky.RealtimeException):
        hint = (
            "this PC runs no real-time kernel, or the user is not in the 'realtime' group (docs/real_robot.md, "
            f"'Before the first run on an arm'); for a dry run on franky-sim set {REALTIME_VARIABLE}=ignore"
        )
    elif isinstance(error, franky.IncompatibleVersionException):
        hint = (
            "the robot's server version does not match the libfranka that franky-control was built with: the "
            "PyPI wheel is for libfranka 0.21 (FR3); a Panda needs franky's wheel for its system version"
        )
    else:
        hint = "is the robot on, FCI activated in Desk, the brakes open, and the address right?"
    return RobotFault(f"no Franka takes commands at {host}: {error} ({hint})")


class FrankaPanda:
    """The real arm.

    Args:
        host: The robot's FCI address (hostname or IP).
        collision_torques: libfranka's collision thresholds (Nm per joint): above them the robot's own reflex
            stops it; cfpred's :class:`~cfpred.robot.safety.SafetyMonitor` stops earlier, on its thresholds.
        payload: What the arm carries beyond the hand (``set_load``): it biases ``tau_ext`` when unset.
        tare_torques: Whether each joint move ends by taring the torque estimate at rest: readings then report
            ``tau_ext_hat_filtered`` less its mean over :data:`TARE_READINGS` at the move's end, so that a
            payload or model error does not bias F_t or the torque stop (franky-sim reports the gravity
            torques themselves as ``tau_ext``: -30 and +22 Nm on joints 2 and 4 at its start pose).
        motion_timeout: Seconds a reset move or a stop may run before it is taken as stalled
            (:meth:`_run_to_end`).
        franky_module: The ``franky`` module (a stand-in in tests); imported when None.
        clock: Monotonic seconds (``time.monotonic``); a stand-in in tests.
        sleep: Sleeps the given seconds (``time.sleep``); a stand-in in tests.

    Raises:
        ImportError: franky-control is not installed.
        RobotFault: no robot answers at ``host``, its server version is not franky's, this PC has no
            real-time kernel (unless :data:`REALTIME_VARIABLE` opts out), it refuses commands, or its
            end-effector frame is not the Franka Hand's.
    """

    def __init__(
        self,
        host: str,
        collision_torques: tuple[float, ...] = DEFAULT_COLLISION_TORQUES,
        payload: Payload = Payload(),
        tare_torques: bool = True,
        motion_timeout: float = MOTION_TIMEOUT,
        franky_module: ModuleType | Any | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (np.isfinite(motion_timeout) and motion_timeout > 0):
            raise ValueError(f"motion_timeout must be a positive number of seconds, got {motion_timeout!r}")
        self._franky = franky = import_franky() if franky_module is None else franky_module
        connection_errors = (
            franky.NetworkException,
            franky.CommandException,
            franky.RealtimeException,
            franky.IncompatibleVersionException,
        )
        config = realtime_config(franky)
        self._realtime = config == franky.RealtimeConfig.Enforce
        try:
            self._robot = franky.Robot(host, realtime_config=config)
            self._keep_priority()
            self._robot.set_collision_behavior(list(collision_torques), list(COLLISION_FORCES))
            self._robot.set_load(payload.mass, list(payload.centre_of_mass), list(payload.inertia))
        except connection_errors as error:
            raise _connection_error(franky, host, error) from error
        self._clock, self._sleep = clock, sleep
        self._next_tick: float | None = None
        self._tare = tare_torques
        self._torque_offset = np.zeros(7)
        self._closed = False
        self.motion_timeout = motion_timeout
        self.stalled_motions = 0
        """Reset moves and stops stopped as stalled (:meth:`_run_to_end`) and run again."""
        self.overruns = 0
        """Periods that ended late (the policy or the camera took longer than a period)."""
        self.periods = 0
        """Control periods from one velocity command to the next (a move or a stop ends a run of them)."""
        self.period_seconds = 0.0
        """Their total length (s): ``periods`` over it is the control loop's rate."""
        self._last_command: float | None = None
        self._command_end: float | None = None
        self.elapsed = 0.0
        """Robot time spent so far (s): the clock's time inside moves and stops, and within a velocity motion
        the whole time from its first command to its last, the learner's time between commands included (the
        arm moves on meanwhile), at least a control period per command as the simulated driver counts it (a
        resumed run sets it to where its log stopped)."""
        try:
            self._check_end_effector(host)
        except RobotFault:
            self.close()  # a refused robot is released, not left connected until garbage collection
            raise

    def _check_end_effector(self, host: str) -> None:
        """Refuses a robot whose ``O_T_EE`` is not cfpred's TCP (Desk's end-effector setting)."""
        reading = self.read()
        expected = PandaKinematics().ee_transform(reading.joints)[:3, 3]
        error = float(np.linalg.norm(reading.ee_pose[:3, 3] - expected))
        if error > EE_POSE_TOLERANCE:
            raise RobotFault(
                f"the Franka at {host} reports its end-effector {1000 * error:.0f} mm from the Franka Hand's TCP: "
                "set the end effector to 'Franka Hand' in Desk (cfpred's reset and targets assume it)"
            )

    def _keep_priority(self) -> None:
        """Without a real-time kernel (``CFPRED_FRANKA_REALTIME=ignore``), keeps libfranka's threads at the
        normal priority (:func:`demote_realtime_threads`); with one, leaves them real-time."""
        if not self._realtime:
            demote_realtime_threads()

    @property
    def control_period(self) -> float:
        """The control period: 1/30 s."""
        return CONTROL_DT

    def read(self) -> RobotReading:
        """The robot's state: q, dq, tau_ext_hat_filtered (less the tare) and O_T_EE, stamped with the clock
        (``time.monotonic``, the cameras' clock too).

        Raises:
            RobotFault: the connection to the robot is lost.
        """
        try:
            state = self._robot.state
        except RuntimeError as error:  # franky's NetworkException is one too; a dropped TCP link is a bare one
            raise RobotFault(f"{LOST_CONNECTION}: {error}") from error
        return RobotReading(
            joints=np.asarray(state.q, dtype=np.float64).reshape(7),
            joint_velocities=np.asarray(state.dq, dtype=np.float64).reshape(7),
            external_torques=self._raw_torques(state) - self._torque_offset,
            ee_pose=np.asarray(state.O_T_EE.matrix, dtype=np.float64).reshape(4, 4),
            time=self._clock(),
        )

    @staticmethod
    def _raw_torques(state: Any) -> np.ndarray:
        return np.asarray(state.tau_ext_hat_filtered, dtype=np.float64).reshape(7)

    def command_joint_velocities(self, velocities: np.ndarray) -> RobotReading:
        """Sends ``velocities`` (rad/s), waits for the end of this control period, returns the state then.

        Raises:
            RobotFault: libfranka stopped the robot (a reflex or a communication error).
        """
        franky = self._franky
        hold = franky.Duration(round(HOLD_MARGIN * CONTROL_DT * 1000))
        start = self._clock()
        # Within a running motion the count goes on from the previous command's end, so the learner's time
        # between two commands is the arm's too; a motion's first command counts from itself.
        counted_from = start if self._next_tick is None or self._command_end is None else self._command_end
        if self._last_command is not None:
            self.periods += 1
            self.period_seconds += start - self._last_command
        self._last_command = start
        try:
            motion = franky.JointVelocityMotion(np.asarray(velocities, dtype=np.float64), hold)
            self._robot.move(motion, asynchronous=True)
            self._keep_priority()
            self._keep_period()
            self._robot.poll_motion()  # raises what went wrong in libfranka's loop meanwhile
        except (franky.ControlException, franky.NetworkException) as error:
            self._next_tick = None
            raise RobotFault(f"the robot stopped: {error}") from error
        except RuntimeError as error:  # the TCP link dropped (the module docstring)
            self._next_tick = None
            raise RobotFault(f"{LOST_CONNECTION}: {error}") from error
        finally:
            self._command_end = self._clock()
            self.elapsed += self._command_end - counted_from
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
        """Brings a running velocity motion to rest, then a synchronous joint move at :data:`RESET_DYNAMICS`;
        tares the torque estimate at its end (``tare_torques``).

        Raises:
            RobotFault: the move was stopped by a reflex, stalled twice (:meth:`_run_to_end`) or the connection
                is lost.
        """
        franky = self._franky
        start = self._clock()
        try:
            self._halt()
            target = np.asarray(joints, dtype=np.float64)
            self._run_to_end(lambda: franky.JointMotion(target, relative_dynamics_factor=RESET_DYNAMICS), "reset move")
        except (franky.ControlException, franky.NetworkException) as error:
            raise RobotFault(f"the reset move stopped: {error}") from error
        except RuntimeError as error:  # the TCP link dropped (the module docstring)
            raise RobotFault(f"{LOST_CONNECTION}: {error}") from error
        finally:
            self._next_tick = None
            self.elapsed += self._clock() - start
        if self._tare:
            raw = [self._raw_torques(self._robot.state) for _ in range(TARE_READINGS)]
            self._torque_offset = np.mean(raw, axis=0)
        return self.read()

    def _halt(self) -> None:
        """Decelerates a running velocity motion with franky's stop motion and waits for its loop to end, so
        that the next motion may be of another type (franky's own ``stop()`` leaves an exception behind)."""
        self._run_to_end(self._franky.JointVelocityStopMotion, "stop")
        self._next_tick = self._last_command = None

    def _run_to_end(self, make_motion: Callable[[], Any], name: str) -> None:
        """Runs the motion ``make_motion`` builds and waits for its end, at most :attr:`motion_timeout` seconds.

        A motion still running then is taken as stalled (franky's synchronous move once waited without end on
        franky-sim, in a reset move of the dry run): franky's ``stop`` preempts it, libfranka's error recovery
        clears the preemption, :attr:`stalled_motions` counts it and the motion runs once more.

        Raises:
            RobotFault: it stalled a second time.
        """
        franky, robot = self._franky, self._robot
        for _ in range(2):  # a stall, then the motion once more
            robot.move(make_motion(), asynchronous=True)
            self._keep_priority()
            if robot.join_motion(self.motion_timeout):  # raises what went wrong in libfranka's loop
                return
            self.stalled_motions += 1
            logger.warning("the %s stalled (running after %g s): stopped, to run again", name, self.motion_timeout)
            robot.stop()
            try:
                robot.join_motion(self.motion_timeout)
            except franky.ControlException:
                pass  # libfranka reports the preemption itself ("Move command preempted")
            robot.recover_from_errors()
        raise RobotFault(
            f"the {name} stalled twice: it was still running after {self.motion_timeout:g} s and was stopped"
        )

    def stop(self) -> RobotReading:
        """Brings the arm to rest within Franka's limits and leaves it ready for any motion.

        Raises:
            RobotFault: the robot is in an error state (a reflex): :meth:`recover` first.
        """
        franky = self._franky
        start = self._clock()
        try:
            self._halt()
        except (franky.ControlException, franky.NetworkException) as error:
            raise RobotFault(f"the robot could not stop under control: {error}") from error
        except RuntimeError as error:  # the TCP link dropped (the module docstring)
            raise RobotFault(f"{LOST_CONNECTION}: {error}") from error
        finally:
            self.elapsed += self._clock() - start
        return self.read()

    def recover(self) -> bool:
        """libfranka's automatic error recovery; False when the robot cannot move (the user stop engaged,
        the connection lost)."""
        franky = self._franky
        try:
            return bool(self._robot.recover_from_errors())
        except (franky.CommandException, franky.NetworkException, franky.ControlException):
            return False

    def close(self) -> None:
        """Brings the arm to rest and disconnects, once: closing again does nothing, and a robot already
        stopped by an error is left as it is."""
        if self._closed:
            return
        self._closed = True
        franky = self._franky
        try:
            self._halt()
        except (franky.ControlException, franky.NetworkException, franky.CommandException, RuntimeError):
            pass  # the robot is already at rest: libfranka's reflex or its lost connection stopped it
        finally:
            del self._robot  # libfranka disconnects when its robot is destroyed: a robot serves one client
