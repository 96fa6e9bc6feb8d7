"""The peg-in-hole scene: the Panda (``assets/panda.xml``), a table, a slot block and a grasped peg.

The robot file knows nothing of the task; this module builds the scene around it with ``mujoco.MjSpec``.
Per-episode variation (grasp pose, slot pose) is not baked in here: the slot and the peg are bodies
without joints whose poses the environment writes into ``model.body_pos`` / ``model.body_quat`` at reset.

Frames the rest of cfpred relies on (names are stable):

* site ``ee``: Franka's TCP on the hand, z along the approach axis.
* site ``peg_tip``: centre of the peg's lower face, z along the peg axis pointing away from the hand.
* site ``hole_entrance``: centre of the hole's opening, z pointing down into the hole; x, y along the
  hole's sides. The peg is aligned at the entrance when ``peg_tip`` coincides with ``hole_entrance``.
* cameras ``eye_in_hand`` (on the hand) and ``third_person`` (fixed, for videos).
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import mujoco
import numpy as np

ROBOT_XML = "panda.xml"

# Collision groups: robot geoms have contype 2 / conaffinity 1 (set in panda.xml), environment geoms
# contype 1 / conaffinity 2, so the robot collides with the environment but not with itself.
_ENV_CONTYPE, _ENV_CONAFFINITY = 1, 2
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 2, 1
# Stiff, nearly inelastic contacts so that a peg driven at full torque does not sink into the walls
# (solref time constant >= 2 timesteps, as MuJoCo's documentation requires for stability).
CONTACT_SOLREF = (0.005, 1.0)
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """Geometry and physics settings of the peg-in-hole scene.

    Attributes:
        peg_width: Side of the peg's square cross-section (m).
        peg_length: Length of the peg (m).
        peg_mass: Mass of the peg (kg).
        clearance: Total clearance between peg and hole (hole side minus peg side, m).
        hole_depth: Depth of the hole (m), chamfer included.
        chamfer: Width (and height) of the 45-degree bevel around the hole's rim (m); 0 for a sharp edge.
            Real slots are chamfered: a peg that lands on the bevel within ``chamfer`` of the hole is guided in
            by the contact force, which makes the last millimetres a matter of compliance, not of perception.
        friction: Sliding friction of the slot, table and peg (MuJoCo takes the larger of two geoms' values).
            Below tan(45 deg) = 1, so that a peg pushed onto the chamfer slides down it into the hole.
        slot_width: Outer side of the square slot block (m).
        slot_base: Thickness of solid material below the hole (m).
        timestep: Physics timestep (s); 1/600 gives 20 substeps per 30 Hz control step.
    """

    peg_width: float = 0.02
    peg_length: float = 0.10
    peg_mass: float = 0.05
    clearance: float = 0.0015
    hole_depth: float = 0.04
    chamfer: float = 0.005
    friction: float = 0.5
    slot_width: float = 0.12
    slot_base: float = 0.01
    timestep: float = 1.0 / 600.0

    def __post_init__(self) -> None:
        positive = (
            "peg_width",
            "peg_length",
            "peg_mass",
            "clearance",
            "hole_depth",
            "friction",
            "slot_width",
            "slot_base",
            "timestep",
        )
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"SceneConfig.{name} must be a positive finite number, got {value!r}")
        if not (np.isfinite(self.chamfer) and 0 <= self.chamfer <= self.hole_depth / 2):
            raise ValueError(
                f"SceneConfig.chamfer must be in [0, hole_depth / 2 = {self.hole_depth / 2}] m, got {self.chamfer!r}"
            )
        if self.hole_width + 2 * self.chamfer + 0.02 > self.slot_width:
            raise ValueError(
                f"SceneConfig.slot_width={self.slot_width} leaves walls thinner than 1 cm around a hole of "
                f"width {self.hole_width:.4f} and its chamfer; use slot_width >= "
                f"{self.hole_width + 2 * self.chamfer + 0.02:.4f}"
            )

    @property
    def hole_width(self) -> float:
        """Side of the square hole (m)."""
        return self.peg_width + self.clearance

    @property
    def slot_height(self) -> float:
        """Height of the slot block above the table (m)."""
        return self.hole_depth + self.slot_base


def robot_spec() -> mujoco.MjSpec:
    """Loads the Panda robot description shipped with cfpred."""
    xml = resources.files("cfpred.sim.assets").joinpath(ROBOT_XML).read_text()
    return mujoco.MjSpec.from_string(xml)


def look_at_quat(
    position: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``position`` looking at ``target``.

    MuJoCo cameras look along their local -z axis with +y up in the image.
    """
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    rotation = np.column_stack([right, true_up, -forward])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    return quat


def _add_box(
    body: mujoco.MjsBody, name: str, half_size, pos, rgba, *, friction: float, quat=(1.0, 0.0, 0.0, 0.0)
) -> None:
    """An environment box that collides with the robot."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(half_size),
        pos=list(pos),
        quat=list(quat),
        rgba=list(rgba),
        friction=[friction, 0.005, 0.0001],  # MuJoCo's default torsional and rolling friction
        contype=_ENV_CONTYPE,
        conaffinity=_ENV_CONAFFINITY,
        solref=list(CONTACT_SOLREF),
        solimp=list(CONTACT_SOLIMP),
    )


def _add_square_ring(
    body: mujoco.MjsBody, name: str, inner: float, outer: float, z_low: float, z_high: float, rgba, friction: float
) -> None:
    """Four boxes around a square opening of half-side ``inner``, out to half-side ``outer``, from z_low to z_high."""
    thickness, half_height, z = outer - inner, (z_high - z_low) / 2, (z_high + z_low) / 2
    offset = inner + thickness / 2
    # Walls at +-x span the full outer width; walls at +-y fill the gap between them.
    _add_box(body, f"{name}_px", (thickness / 2, outer, half_height), (offset, 0, z), rgba, friction=friction)
    _add_box(body, f"{name}_nx", (thickness / 2, outer, half_height), (-offset, 0, z), rgba, friction=friction)
    _add_box(body, f"{name}_py", (inner, thickness / 2, half_height), (0, offset, z), rgba, friction=friction)
    _add_box(body, f"{name}_ny", (inner, thickness / 2, half_height), (0, -offset, z), rgba, friction=friction)


def _add_slot(world: mujoco.MjsBody, config: SceneConfig) -> None:
    """Slot block: a base plate, walls around a square hole and a 45-degree chamfer; origin on the table.

    The chamfer is four plates whose upper faces are the bevels, over walls lowered by the chamfer's height
    next to the hole. Where two plates meet at a corner their union gives the square funnel's surface.
    """
    slot = world.add_body(name="slot", pos=[0.5, 0.0, 0.0])
    half_outer, half_hole, chamfer = config.slot_width / 2, config.hole_width / 2, config.chamfer
    top, colour = config.slot_height, (0.15, 0.35, 0.75, 1.0)
    _add_box(
        slot,
        "slot_base",
        (half_outer, half_outer, config.slot_base / 2),
        (0, 0, config.slot_base / 2),
        colour,
        friction=config.friction,
    )
    _add_square_ring(slot, "slot_wall", half_hole + chamfer, half_outer, config.slot_base, top, colour, config.friction)
    if chamfer > 0:
        _add_square_ring(
            slot, "slot_lip", half_hole, half_hole + chamfer, config.slot_base, top - chamfer, colour, config.friction
        )
        bevel_colour = (0.35, 0.6, 0.95, 1.0)  # lighter, so that the funnel shows in the wrist image
        half_length, half_thickness = chamfer / np.sqrt(2), chamfer / 2
        # Plate centre: the bevel's midpoint moved half a thickness along its inward normal (into the wall).
        radial = half_hole + chamfer / 2 + half_thickness / np.sqrt(2)
        z = top - chamfer / 2 - half_thickness / np.sqrt(2)
        span = half_hole + chamfer
        for name, direction in (("px", (1, 0)), ("nx", (-1, 0)), ("py", (0, 1)), ("ny", (0, -1))):
            # Rotate about the wall's long axis by 45 degrees so the plate's top face rises away from the hole.
            axis = np.array([-direction[1], direction[0], 0.0])
            quat = np.concatenate([[np.cos(np.pi / 8)], -np.sin(np.pi / 8) * axis])
            size = (half_length, span, half_thickness) if direction[1] == 0 else (span, half_length, half_thickness)
            _add_box(
                slot,
                f"slot_chamfer_{name}",
                size,
                (radial * direction[0], radial * direction[1], z),
                bevel_colour,
                friction=config.friction,
                quat=quat,
            )
    # A bright rim on the hole's floor, so the hole stands out in the eye-in-hand image.
    slot.add_geom(
        name="hole_floor_marker",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half_hole, half_hole, 0.0005],
        pos=[0, 0, config.slot_base + 0.0005],
        rgba=[0.95, 0.8, 0.1, 1.0],
        contype=0,
        conaffinity=0,
    )
    # z into the hole: rotate the slot frame by pi about x.
    slot.add_site(
        name="hole_entrance", pos=[0, 0, top], quat=[0, 1, 0, 0], size=[0.004, 0, 0], rgba=[0, 1, 0, 1], group=4
    )


def _add_peg(hand: mujoco.MjsBody, config: SceneConfig) -> None:
    """The peg, a child of the hand with no joint: held rigidly, it cannot slip."""
    peg = hand.add_body(name="peg", pos=[0, 0, 0.1])
    half = config.peg_width / 2
    peg.add_geom(
        name="peg",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, config.peg_length / 2],
        rgba=[0.85, 0.2, 0.15, 1.0],
        mass=config.peg_mass,
        friction=[config.friction, 0.005, 0.0001],
        contype=_ROBOT_CONTYPE,
        conaffinity=_ROBOT_CONAFFINITY,
        solref=list(CONTACT_SOLREF),
        solimp=list(CONTACT_SOLIMP),
    )
    peg.gravcomp = 1.0
    peg.add_site(name="peg_tip", pos=[0, 0, config.peg_length / 2], size=[0.004, 0, 0], rgba=[1, 0, 1, 1], group=4)


def build_spec(config: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """Builds the full scene specification (robot, table, slot, peg, lights, cameras)."""
    spec = robot_spec()
    spec.modelname = "panda_peg_in_hole"
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 0
    # Shadows and multisampling off: on a CPU renderer they cost ~40x per frame.
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]

    world = spec.worldbody
    world.add_light(name="top", pos=[0.4, 0.0, 1.5], dir=[0, 0, -1], castshadow=False, diffuse=[0.6, 0.6, 0.6])
    table = world.add_body(name="table", pos=[0.45, 0.0, -0.02])
    _add_box(table, "table", (0.55, 0.6, 0.02), (0, 0, 0), (0.55, 0.45, 0.35, 1.0), friction=config.friction)
    # Floor-coloured backdrop under the table so that images have no void.
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, -0.75],
        rgba=[0.3, 0.3, 0.3, 1],
        contype=0,
        conaffinity=0,
    )
    _add_slot(world, config)
    _add_peg(spec.body("hand"), config)

    camera_position = np.array([1.35, -0.95, 0.95])
    world.add_camera(
        name="third_person",
        pos=camera_position.tolist(),
        quat=look_at_quat(camera_position, np.array([0.35, 0.0, 0.22])).tolist(),
        fovy=45,
    )
    return spec


def build_model(config: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """Compiles the scene into a ``mujoco.MjModel``."""
    return build_spec(config).compile()
