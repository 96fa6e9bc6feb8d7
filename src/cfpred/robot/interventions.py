"""The operator's corrections during online training, as HIL-SERL's SpaceMouse interventions: while the
operator moves a 6-axis input device, its end-effector twist replaces the policy's action for that step.

A :class:`TwistSource` gives the operator's input as a twist in [-1, 1]^6 (x, y, z, roll, pitch, yaw in the
robot's base frame), or None while the device is at rest; :func:`twist_to_joint_velocities` turns it into
joint velocities through the arm's Jacobian (the damped pseudo-inverse PBVS uses), and the online env's
:class:`~cfpred.rl.wrappers.InterventionWrapper` sends them in the policy's action units, so that the replay
buffer stores the action the arm executed. :class:`SpaceMouse` reads a 3Dconnexion device through
``pyspacemouse`` (the ``spacemouse`` extra, with the system's hidapi).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

INTERVENTIONS = ("spacemouse",)
"""The ``--intervention`` choices: the input devices an operator can correct the policy with."""
OPERATOR_LINEAR_SPEED = 0.05
"""End-effector speed (m/s) of a full deflection of the device's translation axes: cfpred's choice, a
sixth of PBVS's approach cap, so that a correction near the slot stays gentle."""
OPERATOR_ANGULAR_SPEED = 0.3
"""End-effector angular speed (rad/s) of a full deflection of the device's rotation axes: cfpred's choice."""
DEADZONE = 0.05
"""Deflections below this (of the device's [-1, 1] range, per axis) count as the device at rest."""
PSEUDO_INVERSE_DAMPING = 0.02
"""Damping of the Jacobian's pseudo-inverse, as PBVS's default."""


class TwistSource(Protocol):
    """Where an operator's end-effector twist comes from (a SpaceMouse; a script in tests)."""

    def read(self) -> np.ndarray | None:
        """The operator's twist now, (6,) in [-1, 1] (x, y, z, roll, pitch, yaw, base frame), or None when
        the operator is not moving the device."""
        ...

    def close(self) -> None:
        """Releases the device."""
        ...


def twist_to_joint_velocities(twist: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """Joint velocities (rad/s, (7,)) that move the end-effector by ``twist`` (in [-1, 1]^6, a full deflection
    being :data:`OPERATOR_LINEAR_SPEED` and :data:`OPERATOR_ANGULAR_SPEED`) at the joints whose 6 x 7
    base-frame ``jacobian`` (linear rows first) is given.

    Raises:
        ValueError: a twist that is not 6 finite numbers in [-1, 1].
    """
    from cfpred.sim.kinematics import damped_pinv  # MuJoCo: not for the command line's reading of the choices

    twist = np.asarray(twist, dtype=float)
    if twist.shape != (6,) or not np.all(np.isfinite(twist)) or np.abs(twist).max() > 1:
        raise ValueError(f"an operator's twist is 6 finite numbers in [-1, 1], got {twist.tolist()}")
    speeds = np.repeat([OPERATOR_LINEAR_SPEED, OPERATOR_ANGULAR_SPEED], 3)
    return damped_pinv(np.asarray(jacobian, dtype=float), PSEUDO_INVERSE_DAMPING) @ (twist * speeds)


class SpaceMouse:
    """A 3Dconnexion SpaceMouse through ``pyspacemouse``: its six axes as the operator's twist.

    Raises:
        ImportError: ``pyspacemouse`` is not installed.
        RuntimeError: no SpaceMouse opens (none plugged in, or no permission on its hidraw device).
    """

    def __init__(self) -> None:
        try:
            import pyspacemouse
        except ImportError as error:
            raise ImportError(
                "the SpaceMouse needs pyspacemouse (pip install 'cfpred[spacemouse]') and the system's hidapi "
                "(apt install libhidapi-dev)"
            ) from error
        self._device: Any = pyspacemouse.open()
        if not self._device:
            raise RuntimeError(
                "no SpaceMouse opens: is it plugged in, and may this user read its /dev/hidraw device (a udev rule)?"
            )

    def read(self) -> np.ndarray | None:
        """The device's six axes, or None while every one is inside :data:`DEADZONE`."""
        state = self._device.read()
        twist = np.clip([state.x, state.y, state.z, state.roll, state.pitch, state.yaw], -1.0, 1.0)
        return None if np.abs(twist).max() < DEADZONE else twist

    def close(self) -> None:
        """Closes the device."""
        self._device.close()


def open_intervention(name: str) -> TwistSource:
    """The input device ``name`` (one of :data:`INTERVENTIONS`), opened.

    Raises:
        ValueError: an unknown name.
        ImportError, RuntimeError: the device's library is missing or no device opens.
    """
    if name == "spacemouse":
        return SpaceMouse()
    raise ValueError(f"unknown intervention device {name!r}; choose one of {', '.join(INTERVENTIONS)}")
