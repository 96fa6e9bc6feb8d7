"""A stand-in for ``franky`` at the Franka driver's one boundary: a robot that records every call and
reports a fixed state."""

from __future__ import annotations

import types

import numpy as np


class _ControlException(Exception):
    pass


class _NetworkException(Exception):
    pass


class _CommandException(Exception):
    pass


class _Motion:
    def __init__(self, target, duration=None, relative_dynamics_factor=1.0):
        self.target, self.duration = np.asarray(target), duration
        self.relative_dynamics_factor = relative_dynamics_factor


class StandInRobot:
    """What the driver uses of ``franky.Robot``: it records every call."""

    refuse_connection = False

    def __init__(self, host: str) -> None:
        if self.refuse_connection:
            raise _NetworkException("Connection timeout")
        self.host, self.moves, self.recoveries, self.stops = host, [], 0, 0
        self.fail_next_poll = False
        self.collision_behavior = None
        pose = np.eye(4)
        pose[:3, 3] = [0.5, 0.0, 0.3]
        self.state = types.SimpleNamespace(
            q=list(np.linspace(-0.3, 0.3, 7)),
            dq=np.full((7, 1), 0.01),
            tau_ext_hat_filtered=np.arange(7.0).reshape(7, 1),
            O_T_EE=types.SimpleNamespace(matrix=pose),
        )

    def set_collision_behavior(self, torques, forces) -> None:
        self.collision_behavior = (torques, forces)

    def move(self, motion, asynchronous: bool = False) -> None:
        self.moves.append((motion, asynchronous))

    def poll_motion(self) -> bool:
        if self.fail_next_poll:
            self.fail_next_poll = False
            raise _ControlException("cartesian_reflex: Reflex")
        return True

    def recover_from_errors(self) -> bool:
        self.recoveries += 1
        return True

    def stop(self) -> None:
        self.stops += 1


def standin_franky() -> types.SimpleNamespace:
    """A module with what the driver uses of ``franky``."""
    return types.SimpleNamespace(
        Robot=StandInRobot,
        JointVelocityMotion=_Motion,
        JointMotion=_Motion,
        Duration=lambda milliseconds: milliseconds,
        ControlException=_ControlException,
        NetworkException=_NetworkException,
        CommandException=_CommandException,
    )
