"""A robot cell by name: the arm, its wrist camera, and the experimenter's hands.

The real-robot env needs only a driver and a camera; the protocol also needs someone to change how the peg
sits in the gripper (the paper: a person, once the success rate reaches 84 %) and, in the Fig. 7 tests, to
move the peg in the hand or the slot mid-episode. A :class:`RobotCell` is that whole. On the simulated
workcell (:class:`~cfpred.robot.workcell.SimulatedWorkcell`) cfpred re-grasps the peg and moves the slot
itself; on the Franka (:class:`FrankaCell`) it draws the grasp as the simulator would and asks the operator
at the terminal to set it (by hand, or by feeding the peg to the Franka Hand, which grasps it), or to move
the slot by a given displacement, so that the changes stay seeded and logged on a real arm too.
:func:`open_cell` builds either from the names the command line takes (``--robot``, ``--camera``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from cfpred.robot.driver import Camera, RobotDriver
from cfpred.robot.gripper import grasp_fed_peg
from cfpred.robot.success_key import success_key_pressed
from cfpred.task import IMAGE_SIZE

if TYPE_CHECKING:  # the simulated robot imports MuJoCo; the command line reads this module's names
    from cfpred.robot.gripper import FrankaGripper
    from cfpred.robot.simulated import TorqueNoise
    from cfpred.robot.target import GraspGeometry, TaughtTarget

CELLS = ("simulated", "franka")
"""The ``--robot`` choices."""
CAMERA_HELP = (
    "realsense, realsense:SERIAL, opencv:INDEX (a UVC camera at /dev/videoINDEX) or workcell (cfpred's simulated "
    "workcell rendered at the arm's joints: the dry run on franky-sim)"
)
"""What ``--camera`` accepts (the Franka's wrist camera)."""


class TimedDriver(RobotDriver, Protocol):
    """A driver that counts the robot time it has spent (control periods and moves), in seconds.

    ``elapsed`` is writable: a resumed run sets it to where its log stopped.
    """

    elapsed: float


class RobotCell(Protocol):
    """The arm, the wrist camera, and whoever changes the peg's grasp."""

    @property
    def driver(self) -> TimedDriver:
        """The arm."""
        ...

    @property
    def camera(self) -> Camera:
        """The wrist camera."""
        ...

    def regrasp(self, rng: np.random.Generator) -> Any:
        """The peg in a new grasp drawn from ``rng`` (offset along the peg, tilt about the closing axis)."""
        ...

    def nominal_grasp(self) -> Any:
        """The peg back in the grasp the target was taught with."""
        ...

    def grasp_target(self, target: TaughtTarget) -> TaughtTarget:
        """``target``, taught at the taught grasp, moved for the peg's grasp now (where that peg stands
        aligned at the hole entrance)."""
        ...

    def move_slot(self, shift: np.ndarray) -> None:
        """The slot moved by ``shift`` (x, y in the robot's base frame, m) from where the target was taught;
        zeros put it back."""
        ...

    def review_success(self, image: np.ndarray) -> bool:
        """Whether the peg is in truth inserted, asked with the arm held when the success detector says it is
        (``train-policy --review-success``); ``image`` is what the detector judged."""
        ...

    def missed_success(self) -> bool:
        """Whether the operator called a success the detector did not, since last asked (``train-policy
        --success-key``): asked at every step the detector sees none."""
        ...

    def close(self) -> None:
        """Stops the arm and releases the camera."""
        ...


MAX_SLOT_SHIFT = 0.05
"""m: the largest slot displacement radius accepted (``slot_shift``, online and offline), five times the
displacement the paper calls its policy robust to (< 1 cm, Sec. V); a larger value is more likely centimetres
given for metres."""


def check_slot_shift(radius: float, name: str = "slot_shift") -> None:
    """Refuses a slot displacement radius (m) outside [0, :data:`MAX_SLOT_SHIFT`] (or not finite); ``name`` is the
    setting's, for the message.

    Raises:
        ValueError: it is not such a radius.
    """
    if not (math.isfinite(radius) and 0.0 <= radius <= MAX_SLOT_SHIFT):
        raise ValueError(f"{name} must be a radius in [0, {MAX_SLOT_SHIFT}] m, got {radius!r}")


def slot_displacement(radius: float, rng: np.random.Generator) -> np.ndarray:
    """A slot displacement (x, y, 0; m, the robot's base frame) drawn uniformly over the disc of ``radius``
    (:meth:`RobotCell.move_slot`'s argument): the training episodes' (``train-policy --slot-shift``) and the
    offline runs' (``robot collect --slot-shift``)."""
    distance, angle = radius * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
    return np.array([distance * np.cos(angle), distance * np.sin(angle), 0.0])


@dataclasses.dataclass(frozen=True)
class Grasp:
    """A grasp the operator sets: the peg ``offset`` (m) along its axis from the taught grasp, ``tilt`` (rad)
    about the gripper's closing axis."""

    offset: float
    tilt: float

    def instruction(self) -> str:
        """How to set it, in the operator's units."""
        return (
            f"re-grasp the peg {1000 * self.offset:+.1f} mm along its axis from the taught grasp, tilted "
            f"{np.rad2deg(self.tilt):+.1f} deg about the closing axis"
        )

    def feeding_instruction(self) -> str:
        """How to hand the peg to the open gripper at this grasp, in the operator's units."""
        where = (
            "where it was taught"
            if self == NOMINAL_GRASP
            else f"{1000 * self.offset:+.1f} mm along its axis from the taught grasp, tilted "
            f"{np.rad2deg(self.tilt):+.1f} deg about the closing axis"
        )
        return f"hold the peg between the open fingers {where}; the gripper closes on it when you press Enter"


NOMINAL_GRASP = Grasp(0.0, 0.0)


def ask_operator(message: str) -> None:
    """Shows ``message`` and waits for Enter (the Franka cell's default way to reach its operator)."""
    input(f"{message}; then press Enter ")


def ask_operator_yes_no(question: str) -> bool:
    """Shows ``question`` and reads the operator's answer: Enter or y is yes, n is no (asked again otherwise)."""
    while True:
        answer = input(f"{question} [Y/n] ").strip().lower()
        if answer in ("", "y", "yes"):
            return True
        if answer in ("n", "no"):
            return False


class FrankaCell:
    """The Franka, its wrist camera, and the operator who changes the grasp when asked.

    Args:
        driver: The arm (:class:`~cfpred.robot.franka.FrankaPanda`).
        camera: The wrist camera.
        ask: Shows an instruction and returns once the operator has carried it out (:func:`ask_operator`).
        ask_yes_no: Asks the operator a question and returns the answer (:func:`ask_operator_yes_no`).
        gripper: The Franka Hand (:class:`~cfpred.robot.gripper.FrankaGripper`): a grasp change opens it, the
            operator feeds the peg and it grasps (:func:`~cfpred.robot.gripper.grasp_fed_peg`: asked again while
            it closes on nothing); None: the operator re-seats the peg in the closed fingers by hand.
        grasp_geometry: Where the fingers hold the user's peg (measured on it), for :meth:`grasp_target`;
            None: unknown.
    """

    def __init__(
        self,
        driver: TimedDriver,
        camera: Camera,
        ask: Callable[[str], None] = ask_operator,
        ask_yes_no: Callable[[str], bool] = ask_operator_yes_no,
        gripper: FrankaGripper | None = None,
        grasp_geometry: GraspGeometry | None = None,
    ) -> None:
        self.driver, self.camera, self._ask, self._ask_yes_no = driver, camera, ask, ask_yes_no
        self.gripper, self.grasp_geometry = gripper, grasp_geometry
        self.grasp = NOMINAL_GRASP
        self.slot_shift = np.zeros(2)

    def regrasp(self, rng: np.random.Generator) -> Grasp:
        """Draws a grasp from the simulator's ranges (offset, then tilt) and has the operator set it."""
        from cfpred.task import GRASP_OFFSET_RANGE, GRASP_TILT_RANGE

        self._set(Grasp(float(rng.uniform(*GRASP_OFFSET_RANGE)), float(rng.uniform(*GRASP_TILT_RANGE))))
        return self.grasp

    def nominal_grasp(self) -> Grasp:
        """Has the operator put the peg back in the taught grasp, unless it is there."""
        if self.grasp != NOMINAL_GRASP:
            self._set(NOMINAL_GRASP)
        return self.grasp

    def grasp_target(self, target: TaughtTarget) -> TaughtTarget:
        """``target`` moved for the grasp the operator set (:meth:`TaughtTarget.at_grasp`).

        Raises:
            ValueError: the cell was given no :class:`GraspGeometry` of the peg.
        """
        if self.grasp_geometry is None:
            raise ValueError(
                "the Franka cell does not know where the fingers hold the peg: measure its GraspGeometry (hold: "
                "end-effector to the held point, tip: that point to the peg's tip, m) and pass grasp_geometry"
            )
        return target.at_grasp(self.grasp.offset, self.grasp.tilt, self.grasp_geometry)

    def move_slot(self, shift: np.ndarray) -> None:
        """Has the operator move the slot by ``shift`` (x, y, m) from where the target was taught, unless it
        stands there."""
        shift = np.asarray(shift, dtype=np.float64)[:2]
        if np.array_equal(shift, self.slot_shift):
            return
        self.driver.stop()
        self._ask(
            f"move the slot {1000 * shift[0]:+.1f} mm along the robot's x axis and {1000 * shift[1]:+.1f} mm along "
            "its y axis from where the target was taught"
            if shift.any()
            else "put the slot back where the target was taught"
        )
        self.slot_shift = shift

    def review_success(self, image: np.ndarray) -> bool:
        """The operator's answer: is the peg inserted? (The arm is held; the operator looks at the slot.)"""
        return self._ask_yes_no("the success classifiers call this a success: is the peg inserted?")

    def missed_success(self) -> bool:
        """Whether the operator pressed the success key (Ctrl+\\, :mod:`cfpred.robot.success_key`) since
        last asked."""
        return success_key_pressed()

    def _set(self, grasp: Grasp) -> None:
        """The arm held, the operator sets ``grasp``: by hand, or by feeding the peg to the gripper.

        Raises:
            RobotFault: the gripper closed on nothing :data:`~cfpred.robot.gripper.GRASP_TRIES` times, or failed.
        """
        self.driver.stop()
        if self.gripper is None:
            self._ask(grasp.instruction() if grasp != NOMINAL_GRASP else "put the peg back in the taught grasp")
            self.grasp = grasp
            return
        grasp_fed_peg(self.gripper, lambda: self._ask(grasp.feeding_instruction()))
        self.grasp = grasp

    def close(self) -> None:
        """Stops the arm and releases the camera and the gripper (each may have been closed already)."""
        self.driver.close()
        self.camera.close()
        if self.gripper is not None:
            self.gripper.close()


def open_camera(spec: str, image_size: int, driver: RobotDriver) -> Camera:
    """The wrist camera named by ``spec`` (:data:`CAMERA_HELP`) on the arm ``driver`` drives, delivering
    ``image_size`` square frames.

    Raises:
        ValueError: an unknown camera name or a bad index.
        ImportError: the camera's library (the ``robot`` extra) is not installed.
        CameraFault: the camera does not open.
    """
    from cfpred.robot.cameras import OpenCVCamera, RealSenseCamera

    kind, _, detail = spec.partition(":")
    if kind == "workcell" and not detail:
        from cfpred.robot.workcell import MirroredCamera

        return MirroredCamera(driver, image_size)
    if kind == "realsense":
        return RealSenseCamera(image_size, serial=detail or None)
    if kind == "opencv":
        if not detail.isdigit():
            raise ValueError(f"an OpenCV camera is opencv:INDEX (the N of /dev/videoN), got {spec!r}")
        return OpenCVCamera(int(detail), image_size)
    raise ValueError(f"unknown camera {spec!r}; choose {CAMERA_HELP}")


def open_cell(
    robot: str,
    image_size: int = IMAGE_SIZE,
    *,
    host: str | None = None,
    camera: str = "realsense",
    torque_noise: TorqueNoise | None = None,
    torque_thresholds: tuple[float, ...] | None = None,
    seed: int = 0,
    grasp_width: float | None = None,
    grasp_geometry: GraspGeometry | None = None,
) -> RobotCell:
    """The cell ``robot`` names: the simulated workcell (with ``torque_noise`` on its estimate, none when
    None, seeded by ``seed``) or the Franka at ``host`` with the wrist ``camera``, whose own collision
    reflex is set to :data:`~cfpred.robot.franka.REFLEX_FACTOR` times the safety monitor's
    ``torque_thresholds`` (the monitor's defaults when None), so that the monitor's stop comes first. With
    ``grasp_width`` (the peg's width, m) a grasp change is a grasp: the Franka Hand closing on the peg the
    operator feeds it, or the simulated workcell's fingers on the peg it feeds (:class:`~cfpred.robot.
    workcell.SimulatedGripper`). ``grasp_geometry`` says where the Franka's fingers hold the peg
    (:meth:`FrankaCell.grasp_target`); the simulated workcell's is its scene's.

    Raises:
        ValueError: an unknown robot, a Franka without a host, torque noise asked of a real arm (its noise is
            its own), a grasp width the hand cannot close on, a grasp geometry for the simulated workcell, or an
            unknown camera.
        ImportError: the ``robot`` extra is not installed (Franka only).
        RobotFault: no Franka takes commands at ``host``.
        CameraFault: the wrist camera does not open.
    """
    if robot == "simulated" and grasp_geometry is not None:
        raise ValueError("the simulated workcell's grasp geometry is its scene's: --grasp-geometry is the Franka's")
    if robot == "simulated":
        from cfpred.robot.simulated import TorqueNoise
        from cfpred.robot.workcell import SimulatedWorkcell

        return SimulatedWorkcell(
            image_size, torque_noise=torque_noise or TorqueNoise(), seed=seed, grasp_width=grasp_width
        )
    if robot != "franka":
        raise ValueError(f"unknown robot {robot!r}; choose one of {', '.join(CELLS)}")
    if not host:
        raise ValueError("the Franka needs its FCI address: --host (or $CFPRED_ROBOT_IP)")
    if torque_noise is not None and torque_noise.enabled:
        raise ValueError("torque noise and bias are simulated on the simulated workcell only; a Franka's are real")
    from cfpred.robot.franka import REFLEX_FACTOR, FrankaPanda
    from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS

    thresholds = DEFAULT_TORQUE_THRESHOLDS if torque_thresholds is None else torque_thresholds
    driver = FrankaPanda(host, collision_torques=tuple(REFLEX_FACTOR * t for t in thresholds))
    try:
        lens = open_camera(camera, image_size, driver)
    except BaseException:
        driver.close()
        raise
    try:
        from cfpred.robot.gripper import FrankaGripper

        gripper = None if grasp_width is None else FrankaGripper(host, grasp_width)
    except BaseException:
        driver.close()
        lens.close()
        raise
    return FrankaCell(driver, lens, gripper=gripper, grasp_geometry=grasp_geometry)
