"""A stand-in for ``franky`` at the Franka driver's one boundary, for what franky-sim does not model
(libfranka's collision reflex, the user stop, a server of another version): a robot that records every call
and reports a fixed state. Everything franky-sim can show is tested against it (``test_franka_sim.py``)."""

from __future__ import annotations

import enum
import types

import numpy as np

from cfpred.sim.kinematics import PandaKinematics

STANDIN_JOINTS = (0.0, 0.0, 0.0, -2.2, 0.0, 2.2, 0.785)
"""Where the stand-in's arm stands: the end-effector at (0.53, 0, 0.28) m, inside the workspace box."""


class _ControlException(Exception):
    pass


class _NetworkException(Exception):
    pass


class _CommandException(Exception):
    pass


class _RealtimeException(Exception):
    pass


class _IncompatibleVersionException(Exception):
    pass


class _RealtimeConfig(enum.Enum):
    Enforce = 0
    Ignore = 1


class _Motion:
    def __init__(self, target=None, duration=None, relative_dynamics_factor=1.0):
        self.target, self.duration = (None if target is None else np.asarray(target)), duration
        self.relative_dynamics_factor = relative_dynamics_factor


class _StopMotion(_Motion):
    pass


class StandInRobot:
    """What the driver uses of ``franky.Robot``: it records every call.

    Class attributes set by a test (``monkeypatch.setattr``) make the next robot refuse the connection
    (``refuse_connection``: an exception class to raise) or report its end-effector elsewhere (``ee_offset``, m);
    ``stalls`` set on a robot makes its next motions stall.
    """

    refuse_connection: type[Exception] | None = None
    ee_offset = 0.0
    stalls = 0
    """How many of the next motions stall: ``join_motion`` times out on each until ``stop`` preempts it."""

    def __init__(self, host: str, realtime_config: _RealtimeConfig = _RealtimeConfig.Enforce) -> None:
        if self.refuse_connection is not None:
            raise self.refuse_connection("libfranka: Connection timeout")
        self.host, self.realtime_config = host, realtime_config
        self.moves: list[tuple[_Motion, bool]] = []
        self.joins: list[float | None] = []
        self.stalled = False
        self.recoveries = 0
        self.fail_next_poll = False
        self.user_stop = False
        self.collision_behavior = None
        self.load = None
        joints = np.array(STANDIN_JOINTS)
        pose = PandaKinematics().ee_transform(joints)
        pose[0, 3] += self.ee_offset
        self.state = types.SimpleNamespace(
            q=list(joints),
            dq=np.full((7, 1), 0.01),
            tau_ext_hat_filtered=np.arange(7.0).reshape(7, 1),
            O_T_EE=types.SimpleNamespace(matrix=pose),
        )

    def set_collision_behavior(self, torques, forces) -> None:
        self.collision_behavior = (torques, forces)

    def set_load(self, mass, centre_of_mass, inertia) -> None:
        self.load = (mass, centre_of_mass, inertia)

    def move(self, motion, asynchronous: bool = False) -> None:
        if self.user_stop:
            raise _ControlException("libfranka: Move command aborted: User stop pressed!")
        self.moves.append((motion, asynchronous))

    def join_motion(self, timeout: float | None = None) -> bool:
        self.joins.append(timeout)
        if self.stalled:
            self.stalled = False
            raise _ControlException("libfranka: Move command preempted!")
        if self.stalls:
            self.stalls -= 1
            return False
        return True

    def stop(self) -> None:
        self.stalled = True

    def poll_motion(self) -> bool:
        if self.fail_next_poll:
            self.fail_next_poll = False
            raise _ControlException("cartesian_reflex: Reflex")
        return True

    def recover_from_errors(self) -> bool:
        if self.user_stop:  # libfranka: the automatic recovery is rejected while the user stop is pressed
            raise _CommandException("libfranka: command rejected: User stop pressed!")
        self.recoveries += 1
        return True


def standin_franky() -> types.SimpleNamespace:
    """A module with what the driver uses of ``franky``."""
    return types.SimpleNamespace(
        Robot=StandInRobot,
        JointVelocityMotion=_Motion,
        JointMotion=_Motion,
        JointVelocityStopMotion=_StopMotion,
        Duration=lambda milliseconds: milliseconds,
        RealtimeConfig=_RealtimeConfig,
        ControlException=_ControlException,
        NetworkException=_NetworkException,
        CommandException=_CommandException,
        RealtimeException=_RealtimeException,
        IncompatibleVersionException=_IncompatibleVersionException,
    )
