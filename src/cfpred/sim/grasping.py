"""A grasp simulated: the hand's two fingers close on a peg held between them, and the grasp is what they leave.

The task's scene (:mod:`cfpred.sim.scene`) holds the peg rigidly in fixed fingers at a pose the layout names
(:class:`~cfpred.sim.world.EpisodeLayout`'s ``grasp_offset`` and ``grasp_tilt``). That pose has to come from
somewhere when the peg is re-grasped, as in the paper's continuous testing, where a person feeds the peg and
the robot grasps it. :class:`GraspBench` simulates that moment in a MuJoCo model of its own: the hand alone,
approach axis down, its two fingers on slide joints coupled as the Franka Hand's are (one motor, both move),
closing at a set speed until they press with a set force; the peg a free body of the scene's size, mass and
friction, floating where it was fed (the feeder's hand holds it) until the fingers have closed, then let go
under gravity. The pads square the peg up (its rotations about the approach axis and about the pads' width axis
vanish, it is centred between them); what friction keeps is where along its axis it is held and its
rotation about the closing axis, the two numbers of a layout's grasp, read from the peg's pose in the hand.

The finger pads' size and place and the nominal grasp are read from the robot description and the
scene, so the bench's fingers close to exactly the pads of the task's scene.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from cfpred.sim import transforms
from cfpred.sim.scene import CONTACT_SOLIMP, CONTACT_SOLREF, SceneConfig, robot_spec
from cfpred.sim.world import PEG_NOMINAL_OFFSET

SETTLE_TIME = 0.3
"""s: how long the peg hangs in the closed fingers, under gravity, before its grasp is read."""
_FINGER_GAIN = 400.0
"""N s/m: the finger servo's velocity gain: the fingers close at the commanded speed until they touch the peg,
then the servo saturates and they press with the force limit."""
_FINGERS = ("left_finger", "right_finger")


@dataclasses.dataclass(frozen=True)
class FedPeg:
    """Where a feeder holds the peg between the open fingers, in the hand's frame from the nominal grasp.

    Attributes:
        offset: Shift along the approach axis (m); positive sticks out further, as a layout's grasp_offset.
        tilt: Rotation about the fingers' closing axis (rad), as a layout's grasp_tilt.
        shift: Shift along the closing axis (m), off the fingers' centre line.
        roll: Rotation about the pads' width axis (rad): the peg's faces not parallel to the pads.
        yaw: Rotation about the approach axis (rad).
    """

    offset: float
    tilt: float
    shift: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0


@dataclasses.dataclass(frozen=True)
class GraspOutcome:
    """What the fingers left: where they stopped, and the peg's grasp in the hand.

    Attributes:
        width: Where the fingers stopped, pad to pad (m): the peg's width when they hold it, less when they
            closed on nothing or the peg slid out (a gripper's only reading of its grasp).
        offset: The peg's shift along the approach axis from the nominal grasp (m).
        tilt: The peg's rotation about the closing axis (rad).
        residual: The rest of the peg's pose from a layout's grasp: shift along the closing axis and along the
            pads' width (m), rotation about the pads' width axis and about the approach axis (rad). Near zero
            for a held peg fed centred across the pads' width (a layout has no such parameters).
    """

    width: float
    offset: float
    tilt: float
    residual: tuple[float, float, float, float]


class GraspBench:
    """The hand with moving fingers and a free peg: :meth:`grasp` closes the fingers on a fed peg.

    Args:
        scene: The peg's size, mass and friction (the task scene's).
        opening: The fingers' widest opening, pad to pad (m).
        speed: How fast the fingers close (m/s, pad to pad).
        force: The force the fingers press with once they touch (N).

    Raises:
        ValueError: the peg is not narrower than the opening, or a setting is not positive.
    """

    def __init__(self, scene: SceneConfig, opening: float, speed: float, force: float) -> None:
        for name, value in (("opening", opening), ("speed", speed), ("force", force)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"GraspBench's {name} must be a positive finite number, got {value!r}")
        if not scene.peg_width < opening:
            raise ValueError(f"a peg {scene.peg_width} m wide does not fit between fingers opening {opening} m")
        self.scene, self.opening, self.speed = scene, opening, speed
        self.model = _build_model(scene, opening, force)
        self.data = mujoco.MjData(self.model)
        self._peg = self.model.body("peg").id
        self._peg_joint = self.model.joint("peg").qposadr[0]
        self._finger_joint = self.model.joint(_FINGERS[0]).qposadr[0]

    def grasp(self, fed: FedPeg) -> GraspOutcome:
        """Opens the fingers, has the peg held at ``fed``, closes them on it, lets go and reads the grasp."""
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[self._finger_joint : self._finger_joint + 2] = self.opening / 2
        position, rotation = _fed_pose(fed)
        data.qpos[self._peg_joint : self._peg_joint + 3] = position
        data.qpos[self._peg_joint + 3 : self._peg_joint + 7] = transforms.rotation_to_quat(rotation)
        model.body_gravcomp[self._peg] = 1.0  # the feeder holds it
        data.ctrl[:] = -self.speed / 2  # each finger's half of the closing speed
        closing_time = (self.opening - self.scene.peg_width) / self.speed + 0.1
        mujoco.mj_step(model, data, nstep=round(closing_time / self.scene.timestep))
        model.body_gravcomp[self._peg] = 0.0  # let go
        mujoco.mj_step(model, data, nstep=round(SETTLE_TIME / self.scene.timestep))
        return self._outcome()

    def _outcome(self) -> GraspOutcome:
        """The fingers' width and the peg's pose in the hand (the bench's world frame is the hand's)."""
        position = self.data.xpos[self._peg].copy()
        rotation = self.data.xmat[self._peg].reshape(3, 3)
        tilt = float(np.arctan2(rotation[0, 2], rotation[2, 2]))
        # What is left of the rotation once the tilt about the closing axis (y) is taken out.
        rest = transforms.rotation_to_rotvec(transforms.rotation_about_axis(np.eye(3)[1], tilt).T @ rotation)
        return GraspOutcome(
            width=2 * float(self.data.qpos[self._finger_joint]),
            offset=float(position[2] - PEG_NOMINAL_OFFSET),
            tilt=tilt,
            residual=(float(position[1]), float(position[0]), float(rest[0]), float(rest[2])),
        )


def _fed_pose(fed: FedPeg) -> tuple[np.ndarray, np.ndarray]:
    """The peg's centre and rotation in the hand's frame for ``fed``."""
    axis = lambda i: np.eye(3)[i]
    rotation = (
        transforms.rotation_about_axis(axis(2), fed.yaw)
        @ transforms.rotation_about_axis(axis(0), fed.roll)
        @ transforms.rotation_about_axis(axis(1), fed.tilt)
    )
    return np.array([0.0, fed.shift, PEG_NOMINAL_OFFSET + fed.offset]), rotation


def _build_model(scene: SceneConfig, opening: float, force: float) -> mujoco.MjModel:
    """The hand (the bench's world frame) with two sliding fingers, a motor closing them, and the peg.

    The palm is left out: the task's scene lets the peg's far end reach into it (robot geoms do not collide
    with each other there), so here it would push on a peg the scene holds where it stands."""
    pad = next(geom for geom in robot_spec().body("hand").geoms if geom.name == _FINGERS[0])
    pad_half = np.array(pad.size)
    pad_centre = float(pad.pos[2])

    spec = mujoco.MjSpec()
    spec.modelname = "grasp_bench"
    spec.option.timestep = scene.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # the stiff finger servo, stably
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # Friction stiffer than the normal forces, and no slip left by soft contacts: a pinched peg does not creep.
    spec.option.impratio = 10
    spec.option.noslip_iterations = 10
    # The hand's approach axis (+z) points down, as when the arm inserts: gravity pulls the peg out of the grasp.
    spec.option.gravity = [0.0, 0.0, 9.81]
    world = spec.worldbody
    friction = [scene.friction, 0.005, 0.0001]
    for name, side in zip(_FINGERS, (1.0, -1.0)):
        finger = world.add_body(name=name)
        finger.add_joint(
            name=name,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, side, 0.0],
            range=[0.0, opening / 2],
            damping=5.0,
            armature=0.1,  # kg: the motor's inertia seen at the fingers (lighter, the pinched peg creeps)
        )
        finger.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=pad_half.tolist(),
            pos=[0.0, side * pad_half[1], pad_centre],  # the pad's inner face at the joint's position
            mass=0.015,
            friction=friction,
            solref=list(CONTACT_SOLREF),
            solimp=list(CONTACT_SOLIMP),
        )
    # One motor drives both fingers in the Franka Hand: here a servo on each, given one command, and a
    # constraint that mirrors them, so that the pads meet at the centre line.
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1=_FINGERS[1],
        name2=_FINGERS[0],
        objtype=mujoco.mjtObj.mjOBJ_JOINT,
        solref=list(CONTACT_SOLREF),
        solimp=list(CONTACT_SOLIMP),
    )
    for name in _FINGERS:
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[_FINGER_GAIN] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, 0.0, -_FINGER_GAIN] + [0.0] * 7,
            forcerange=[-force, force],
            forcelimited=True,
            ctrlrange=[-1.0, 1.0],
        )
    peg = world.add_body(name="peg", gravcomp=1.0)  # compiled with gravity compensation, so it can be switched
    peg.add_freejoint(name="peg")
    half = scene.peg_width / 2
    peg.add_geom(
        name="peg",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, scene.peg_length / 2],
        mass=scene.peg_mass,
        friction=friction,
        solref=list(CONTACT_SOLREF),
        solimp=list(CONTACT_SOLIMP),
    )
    return spec.compile()
