"""The hand at a grasp change: open for the peg to be fed, then a grasp that must hold it.

The paper's continuous testing (Fig. 5: "human randomly feeding the peg, robot grasping the peg, and
inserting the peg") and its grasp change at 84 % have a person hand the peg to the robot, which grasps it.
A cell with a gripper changes the grasp by :func:`grasp_fed_peg`: it opens the fingers, has the peg fed
between them at the drawn grasp, and closes them; the grasp counts when the fingers stopped within
:data:`GRASP_EPSILON` of the peg's width (franky's ``Gripper.grasp`` reports the same), else it is fed again.
On the Franka cell (:class:`~cfpred.robot.cells.FrankaCell`) that is the Franka Hand (:class:`FrankaGripper`)
and an operator at the terminal; on the simulated workcell it is
:class:`~cfpred.robot.workcell.SimulatedGripper`, the fingers of :class:`~cfpred.sim.grasping.GraspBench`
closing on a peg the cell feeds, whose grasp is what they leave.
Without a gripper the peg is re-seated by hand (the Franka's operator) or placed (the simulated workcell).
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import Any, Protocol

from cfpred.robot.driver import RobotFault

HAND_OPENING = 0.08
"""m: the Franka Hand's widest opening (its 80 mm stroke, Franka Emika's datasheet; franky-sim's ``max_width``
reads the same): no wider peg fits between the fingers."""
GRASP_SPEED = 0.05
"""m/s: how fast the fingers close and open: cfpred's choice, half the Franka Hand's largest (0.1 m/s,
frankx's ``Gripper.max_speed``)."""
GRASP_FORCE = 40.0
"""N: the grasping force, cfpred's choice: enough to hold a 50 g peg against the insertion's contact forces
(the Franka Hand holds up to 70 N continuously, Franka Emika's datasheet)."""
GRASP_EPSILON = 0.005
"""m: how far from the commanded width the fingers may stop and still count as grasping (libfranka's
default ``epsilon_inner`` and ``epsilon_outer``)."""
GRASP_TRIES = 3
"""Times a cell has the peg fed before a grasp that closes on nothing is a fault."""


def check_peg_width(width: float) -> None:
    """Refuses a peg ``width`` (m) the hand cannot close on.

    Raises:
        ValueError: ``width`` does not lie between 0 and :data:`HAND_OPENING`.
    """
    if not 0 < width < HAND_OPENING:
        raise ValueError(f"the peg's width must lie between 0 and the hand's opening ({HAND_OPENING} m), got {width}")


class Gripper(Protocol):
    """What a cell uses of its hand at a grasp change."""

    width: float
    """The peg's width (m): the width a grasp must stop at."""

    def open(self) -> None:
        """Opens the fingers fully."""
        ...

    def grasp(self) -> bool:
        """Closes the fingers; whether they stopped within :data:`GRASP_EPSILON` of :attr:`width`."""
        ...

    @property
    def finger_width(self) -> float:
        """How far apart the fingers stand now (m)."""
        ...


def grasp_fed_peg(gripper: Gripper, feed: Callable[[], None]) -> None:
    """Opens ``gripper``, has the peg fed (``feed()``) and grasps, up to :data:`GRASP_TRIES` times.

    Raises:
        RobotFault: the fingers closed on nothing :data:`GRASP_TRIES` times (the gripper's own faults pass).
    """
    for _ in range(GRASP_TRIES):
        gripper.open()
        feed()
        if gripper.grasp():
            return
    raise RobotFault(
        f"the gripper closed on nothing {GRASP_TRIES} times (fingers at {1000 * gripper.finger_width:.1f} "
        f"mm, the peg is {1000 * gripper.width:.1f} mm): check the peg's width (--grasp-width)"
    )


class FrankaGripper:
    """The Franka Hand of the arm at ``host``, grasping a peg ``width`` wide.

    Args:
        host: The robot's FCI address (the gripper's server listens beside the arm's).
        width: The peg's width between the fingers (m).
        franky_module: The ``franky`` module; imported when None.

    Raises:
        ValueError: ``width`` is not a positive width the hand can close on.
        RobotFault: no gripper answers at ``host``.
    """

    def __init__(self, host: str, width: float, franky_module: ModuleType | Any | None = None) -> None:
        from cfpred.robot.franka import import_franky

        check_peg_width(width)
        self._franky = franky = import_franky() if franky_module is None else franky_module
        try:
            self._gripper: Any = franky.Gripper(host)
        except (franky.NetworkException, franky.CommandException) as error:
            raise RobotFault(
                f"no Franka Hand answers at {host}: {error} (is the hand attached and homed in Desk?)"
            ) from error
        self.host, self.width = host, width

    def open(self) -> None:
        """Opens the fingers fully.

        Raises:
            RobotFault: the hand refused or the connection is lost.
        """
        self._call("open", lambda: self._gripper.open(GRASP_SPEED))

    def grasp(self) -> bool:
        """Closes the fingers on the peg; whether they stopped within :data:`GRASP_EPSILON` of its width.

        Raises:
            RobotFault: the hand refused or the connection is lost.
        """
        return self._call(
            "grasp", lambda: self._gripper.grasp(self.width, GRASP_SPEED, GRASP_FORCE, GRASP_EPSILON, GRASP_EPSILON)
        )

    @property
    def finger_width(self) -> float:
        """How far apart the fingers stand now (m)."""
        return float(self._gripper.width) if self._gripper is not None else float("nan")

    def close(self) -> None:
        """Drops the connection (franky's gripper disconnects when destroyed; franky-sim serves one client at a
        time, and a second connection waits for the first to go). A second close does nothing."""
        self._gripper = None

    def _call(self, what: str, command: Any) -> bool:
        """``command()``, with franky's errors as one-line :class:`RobotFault` s.

        Raises:
            RobotFault: also after :meth:`close`.
        """
        if self._gripper is None:
            raise RobotFault(f"the Franka Hand at {self.host} was closed: it cannot {what}")
        try:
            return bool(command())
        except (self._franky.NetworkException, self._franky.CommandException, RuntimeError) as error:
            raise RobotFault(f"the Franka Hand at {self.host} did not {what}: {error}") from error
