"""The simulated robot cell: the MuJoCo world, the robot and camera on it, and the experimenter's hands.

On the real robot a person places the slot, puts the peg in the gripper and hand-guides the arm to teach
the target; here :class:`SimulatedWorkcell` does those things to the world, while the real-robot env sees
only its :attr:`~SimulatedWorkcell.driver` and :attr:`~SimulatedWorkcell.camera`. It also knows the
ground truth, to measure what the real system must estimate (the classifiers' errors).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from cfpred.robot.driver import RobotDriver, RobotReading
from cfpred.robot.gripper import (
    GRASP_EPSILON,
    GRASP_FORCE,
    GRASP_SPEED,
    HAND_OPENING,
    check_peg_width,
    grasp_fed_peg,
)
from cfpred.robot.simulated import SimulatedCamera, SimulatedPanda, TorqueNoise
from cfpred.robot.target import GraspGeometry, TaughtTarget
from cfpred.sim.grasping import FedPeg, GraspBench, GraspOutcome
from cfpred.sim.kinematics import solve_ik
from cfpred.sim.scene import SceneConfig
from cfpred.sim.world import PEG_NOMINAL_OFFSET, EpisodeLayout, PegInHoleWorld
from cfpred.task import (
    GRASP_OFFSET_RANGE,
    GRASP_TILT_RANGE,
    IMAGE_SIZE,
    SLOT_X_RANGE,
    SLOT_Y_RANGE,
    SLOT_YAW_RANGE,
    SUCCESS_DEPTH,
    SUCCESS_TILT,
)

FEED_SHIFT_RANGE = (-0.003, 0.003)
"""m: how far off the fingers' centre line the simulated feeder holds the peg, along the closing axis (cfpred's
choice: a hand's misplacement, which the closing fingers remove)."""
FEED_ROLL_RANGE = (-0.035, 0.035)
"""rad: the fed peg's rotation about the pads' width axis, its faces not parallel to the pads (cfpred's choice,
about 2 degrees; the pads square it up)."""
FEED_YAW_RANGE = (-0.035, 0.035)
"""rad: the fed peg's rotation about the approach axis (cfpred's choice, about 2 degrees; the pads square it up,
shifting it up to 0.7 mm across their width, which a layout cannot hold: docs/real_robot.md)."""


def centre_layout() -> EpisodeLayout:
    """The slot at the centre of its ranges, unrotated, and the nominal grasp: the paper's training setup."""
    return EpisodeLayout(
        slot_position=np.array([np.mean(SLOT_X_RANGE), np.mean(SLOT_Y_RANGE), 0.0]),
        slot_yaw=float(np.mean(SLOT_YAW_RANGE)),
        grasp_offset=0.0,
        grasp_tilt=0.0,
    )


def random_grasp(layout: EpisodeLayout, rng: np.random.Generator) -> EpisodeLayout:
    """``layout`` with a grasp drawn from the full ranges (offset, then tilt)."""
    return dataclasses.replace(
        layout,
        grasp_offset=float(rng.uniform(*GRASP_OFFSET_RANGE)),
        grasp_tilt=float(rng.uniform(*GRASP_TILT_RANGE)),
    )


def fed_at(layout: EpisodeLayout, rng: np.random.Generator) -> FedPeg:
    """The peg as the simulated workcell feeds it for ``layout``'s grasp: that offset and tilt, with a hand's
    misplacement drawn from ``rng`` (shift, roll, then yaw; :data:`FEED_SHIFT_RANGE` and the others)."""
    return FedPeg(
        offset=layout.grasp_offset,
        tilt=layout.grasp_tilt,
        shift=float(rng.uniform(*FEED_SHIFT_RANGE)),
        roll=float(rng.uniform(*FEED_ROLL_RANGE)),
        yaw=float(rng.uniform(*FEED_YAW_RANGE)),
    )


class SimulatedGripper:
    """Fingers that close on the simulated workcell's peg where it is fed: a
    :class:`~cfpred.sim.grasping.GraspBench` with the Franka Hand's opening, speed and force.

    Args:
        scene: The workcell's scene: its peg is what the fingers close on.
        width: The peg's width a grasp must stop at (m): the scene's, or every grasp fails, as a real hand's
            would on a peg of another width.

    Raises:
        ValueError: ``width`` is not a positive width the hand can close on.
    """

    def __init__(self, scene: SceneConfig, width: float) -> None:
        check_peg_width(width)
        self.width = width
        self._bench = GraspBench(scene, HAND_OPENING, GRASP_SPEED, GRASP_FORCE)
        self._fed: FedPeg | None = None
        self.outcome: GraspOutcome | None = None
        """What the last grasp left (the fingers' width, the peg's pose in the hand); None while open."""

    def open(self) -> None:
        """Opens the fingers: the peg they held is let go."""
        self._fed, self.outcome = None, None

    def feed(self, fed: FedPeg) -> None:
        """The peg held between the open fingers at ``fed``."""
        self._fed = fed

    def grasp(self) -> bool:
        """Closes the fingers (on the fed peg, or on nothing); whether they stopped within
        :data:`~cfpred.robot.gripper.GRASP_EPSILON` of :attr:`width`."""
        # Nothing fed: a peg out of the fingers' reach, beyond the open hand.
        fed = self._fed if self._fed is not None else FedPeg(offset=0.0, tilt=0.0, shift=HAND_OPENING)
        self.outcome = self._bench.grasp(fed)
        return abs(self.outcome.width - self.width) <= GRASP_EPSILON

    @property
    def finger_width(self) -> float:
        """How far apart the fingers stand now (m): the last grasp's width, the full opening while open."""
        return self.outcome.width if self.outcome is not None else HAND_OPENING


class SimulatedWorkcell:
    """A world with a :class:`SimulatedPanda` and a :class:`SimulatedCamera` on it.

    Args:
        image_size: Side of the wrist camera's images.
        scene: Geometry and physics of the scene.
        torque_noise: Noise and bias of the driver's torque estimate.
        seed: Seed of the torque noise (the grasps' draws come from their caller's generator).
        grasp_width: With a width (m), a grasp change is a grasp: the cell feeds the peg between the open
            fingers of a :class:`SimulatedGripper` and the peg is held where they leave it; None: the peg is
            placed at the drawn grasp.

    Attributes:
        grasp_geometry: Where the hand holds the peg (from the scene), for :meth:`grasp_target`.
        gripper: The fingers that grasp the peg at a grasp change; None without ``grasp_width``.
        drawn_grasp: The grasp the cell drew last, (offset m, tilt rad): what a cell knows of a grasp it had
            made; the peg's own grasp (:attr:`layout`) differs by what the fingers did to it.
    """

    def __init__(
        self,
        image_size: int = IMAGE_SIZE,
        scene: SceneConfig = SceneConfig(),
        torque_noise: TorqueNoise = TorqueNoise(),
        seed: int = 0,
        grasp_width: float | None = None,
    ) -> None:
        self.gripper = None if grasp_width is None else SimulatedGripper(scene, grasp_width)
        self.drawn_grasp = (0.0, 0.0)
        self.world = PegInHoleWorld(scene, image_size)
        ee_height = float(self.world.model.site_pos[self.world.ee_site][2])  # the end-effector site in the hand
        self.grasp_geometry = GraspGeometry(hold=PEG_NOMINAL_OFFSET - ee_height, tip=scene.peg_length / 2)
        self.driver = SimulatedPanda(self.world, torque_noise, seed=seed)
        self.camera = SimulatedCamera(self.world, clock=lambda: self.driver.elapsed)
        self.layout = centre_layout()
        self._taught_slot = self.layout.slot_position.copy()  # where the slot stands while a target is taught
        self.world.place_arm(self.world.arm.ready_pose)
        self.set_layout(self.layout)

    def set_layout(self, layout: EpisodeLayout) -> None:
        """Moves the slot and re-seats the peg in the hand, leaving the arm where it is."""
        self.layout = layout
        self.world.apply_layout(layout)
        self.world.place_arm(self.world.arm.joint_positions)

    def regrasp(self, rng: np.random.Generator) -> EpisodeLayout:
        """A new random grasp (offset along the peg, tilt about the closing axis) drawn from ``rng``: placed,
        or, with a :attr:`gripper`, fed at that grasp, misplaced by a hand's error (drawn from ``rng`` after
        the grasp, afresh for each try), and grasped. The slot stays.

        Raises:
            RobotFault: the gripper closed on nothing :data:`~cfpred.robot.gripper.GRASP_TRIES` times.
        """
        drawn = random_grasp(self.layout, rng)
        if self.gripper is None:
            self.set_layout(drawn)
        else:
            gripper = self.gripper
            self._grasp(lambda: gripper.feed(fed_at(drawn, rng)))  # a fresh misplacement each try
        self.drawn_grasp = (drawn.grasp_offset, drawn.grasp_tilt)
        return self.layout

    def nominal_grasp(self) -> EpisodeLayout:
        """The peg back at the nominal grasp (no offset, no tilt); the slot stays. Placed, or, with a
        :attr:`gripper`, fed there exactly (as by a jig) and grasped, unless the cell's last grasp was the
        nominal one.

        Raises:
            RobotFault: the gripper closed on nothing :data:`~cfpred.robot.gripper.GRASP_TRIES` times.
        """
        if self.gripper is None:
            self.set_layout(dataclasses.replace(self.layout, grasp_offset=0.0, grasp_tilt=0.0))
        elif self.drawn_grasp != (0.0, 0.0):
            gripper = self.gripper
            self._grasp(lambda: gripper.feed(FedPeg(offset=0.0, tilt=0.0)))
        self.drawn_grasp = (0.0, 0.0)
        return self.layout

    def _grasp(self, feed: Callable[[], None]) -> None:
        """Grasps the peg ``feed`` puts between the open fingers and holds it where they left it."""
        assert self.gripper is not None
        grasp_fed_peg(self.gripper, feed)
        outcome = self.gripper.outcome
        assert outcome is not None  # a grasp that held has an outcome
        self.set_layout(dataclasses.replace(self.layout, grasp_offset=outcome.offset, grasp_tilt=outcome.tilt))

    def grasp_target(self, target: TaughtTarget) -> TaughtTarget:
        """``target``, taught at the nominal grasp, moved for the grasp the cell drew (:meth:`TaughtTarget.at_grasp`
        with the scene's :attr:`grasp_geometry`): what a cell that knows the grasp it asked for can compute.
        Placed, that is the peg's grasp; grasped, the fingers have moved the peg from it a little."""
        return target.at_grasp(*self.drawn_grasp, self.grasp_geometry)

    def move_slot(self, shift: np.ndarray) -> None:
        """The slot moved by ``shift`` (x, y, m) from where it stood at the start (where targets are taught);
        zeros put it back. The arm stays where it is."""
        position = self._taught_slot + np.array([shift[0], shift[1], 0.0])
        self.set_layout(dataclasses.replace(self.layout, slot_position=position))

    def guide_to_target(self) -> RobotReading:
        """Hand-guides the arm to where the peg stands aligned at the hole entrance (the teaching pose)."""
        world = self.world
        rest = world.arm.ready_pose
        result = solve_ik(world.model, world.data, world.ee_site, world.target_transform(), q_init=rest, q_rest=rest)
        if not result.converged():
            raise RuntimeError("the target is out of the arm's reach: place the slot nearer the robot")
        return self.driver.move_to_joints(result.qpos)

    def teach(self) -> TaughtTarget:
        """The target as a user teaches it: guide the arm there, then record the robot's own pose reading."""
        reading = self.guide_to_target()
        return TaughtTarget(reading.ee_pose, reading.joints, robot="simulated")

    def is_success(self, success_depth: float = SUCCESS_DEPTH) -> bool:
        """Ground truth: the peg inserted to ``success_depth``, within the clearance and aligned."""
        return self.world.is_inserted(success_depth, SUCCESS_TILT)

    def review_success(self, image: np.ndarray) -> bool:
        """The simulated operator's answer to a success call: the simulator's ground truth
        (:meth:`is_success`), an operator who never errs."""
        return self.is_success()

    def missed_success(self) -> bool:
        """The simulated operator's success key: pressed the moment the peg is in (:meth:`is_success`), as by
        an operator who watches every step and never errs."""
        return self.is_success()

    def insertion_depth(self) -> float:
        """Ground truth: how deep the peg's tip is in the hole (m; negative above its entrance)."""
        return float(self.world.ground_truth()["insertion_depth"])

    def close(self) -> None:
        """Releases the renderers."""
        self.world.close()


class MirroredCamera:
    """A wrist camera for an arm that has none: cfpred's simulated workcell (the slot at the centre, the
    nominal grasp) rendered with its arm at the joints ``driver`` reads.

    For the dry run on franky-sim, whose arm has no camera and no slot: the task and the classifiers see the
    scene they would see on the workcell, at the pose franky-sim's physics reached. Nothing in the image
    touches the arm: a peg that franky-sim drives into the slot's place is drawn inside it.

    Args:
        driver: The arm whose joints place the rendered arm.
        image_size: Side of the frames.
    """

    def __init__(self, driver: RobotDriver, image_size: int = IMAGE_SIZE) -> None:
        self._driver = driver
        self.workcell: SimulatedWorkcell | None = SimulatedWorkcell(image_size)
        self.frame_time: float | None = None

    def frame(self) -> np.ndarray:
        """The wrist camera's view at the arm's current joints, stamped with the time of their reading."""
        if self.workcell is None:
            raise RuntimeError("the mirrored camera is closed")
        reading = self._driver.read()
        self.workcell.world.place_arm(reading.joints)
        self.frame_time = reading.time
        return self.workcell.camera.frame()

    def close(self) -> None:
        """Releases the renderers (again: nothing)."""
        if self.workcell is not None:
            self.workcell.close()
            self.workcell = None
