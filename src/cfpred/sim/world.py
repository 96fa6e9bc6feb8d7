"""The simulated peg-in-hole world: the compiled scene, its physics and renderers, and its ground truth.

One source of the task's physics for both faces of cfpred: :class:`cfpred.envs.PegInHoleEnv` (the
simulator's env, which may read the ground truth) and :class:`cfpred.robot.simulated.SimulatedPanda` (the
same physics behind the robot driver interface, for the real-robot env, which may not).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from cfpred.sim import transforms
from cfpred.sim.kinematics import site_transform
from cfpred.sim.robot import PandaArm
from cfpred.sim.scene import SceneConfig, build_model

CONTROL_DT = 1.0 / 30.0
"""Policy period (s): the paper's 30 Hz, matching its camera's frame rate."""

PEG_NOMINAL_OFFSET = 0.1
"""Peg centre from the hand origin along the approach axis at the nominal grasp (m)."""

_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
"""MuJoCo's warnings of a diverged integration, after which it resets the state to the model's defaults."""

_ROBOT_BODIES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand", "peg")


@dataclasses.dataclass(frozen=True)
class EpisodeLayout:
    """Where the slot stands and how the hand holds the peg.

    Attributes:
        slot_position: Slot origin on the table (x, y, 0) in the robot base frame (m).
        slot_yaw: Slot rotation about the vertical (rad).
        grasp_offset: Peg shift along its axis from the nominal grasp (m); positive sticks out further.
        grasp_tilt: Peg rotation about the fingers' closing axis (rad).
    """

    slot_position: np.ndarray
    slot_yaw: float
    grasp_offset: float
    grasp_tilt: float


class PegInHoleWorld:
    """The scene of :mod:`cfpred.sim.scene` with its physics state, stepped at the 30 Hz control period.

    Args:
        scene: Geometry and physics of the scene.
        image_size: Side of the eye-in-hand image.

    Raises:
        ValueError: ``scene.timestep`` does not divide the control period.
    """

    def __init__(self, scene: SceneConfig, image_size: int) -> None:
        frame_skip = CONTROL_DT / scene.timestep
        if abs(frame_skip - round(frame_skip)) > 1e-6:
            raise ValueError(f"scene.timestep={scene.timestep} must divide the control period 1/30 s exactly")
        self.scene = scene
        self.image_size = int(image_size)
        self.frame_skip = round(frame_skip)
        self.model = build_model(scene)
        self.data = mujoco.MjData(self.model)
        self.arm = PandaArm(self.model, self.data)
        site = lambda name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        body = lambda name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        self.ee_site, self.tip_site, self.hole_site = site("ee"), site("peg_tip"), site("hole_entrance")
        self.slot_body, self.peg_body = body("slot"), body("peg")
        self.eye_camera = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "eye_in_hand")
        robot_bodies = {body(name) for name in _ROBOT_BODIES}
        self._robot_geoms = np.array([self.model.geom_bodyid[g] in robot_bodies for g in range(self.model.ngeom)])
        self._peg_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "peg")
        self._image_renderer: mujoco.Renderer | None = None
        self._video_renderer: mujoco.Renderer | None = None

    # ------------------------------------------------------------------ layout and motion

    def apply_layout(self, layout: EpisodeLayout) -> None:
        """Places the slot and the peg in the hand (call ``mj_forward`` afterwards)."""
        self.model.body_pos[self.slot_body] = layout.slot_position
        self.model.body_quat[self.slot_body] = transforms.rotation_to_quat(
            transforms.rotation_about_axis(np.array([0.0, 0.0, 1.0]), layout.slot_yaw) if layout.slot_yaw else np.eye(3)
        )
        # Tilt about the hand's y axis (the fingers' closing direction), so the finger pads stay flat on the peg.
        self.model.body_pos[self.peg_body] = [0.0, 0.0, PEG_NOMINAL_OFFSET + layout.grasp_offset]
        self.model.body_quat[self.peg_body] = transforms.rotation_to_quat(
            transforms.rotation_about_axis(np.array([0.0, 1.0, 0.0]), layout.grasp_tilt)
            if layout.grasp_tilt
            else np.eye(3)
        )

    def place_arm(self, joints: np.ndarray) -> None:
        """Puts the arm at rest at ``joints`` with zero velocity command, and updates the derived state.

        The solver's warm start is cleared too, so that what follows depends on ``joints`` alone."""
        self.data.qacc_warmstart[:] = 0.0
        self.arm.set_joint_positions(joints)
        self.arm.command_joint_velocities(np.zeros(len(joints)))
        mujoco.mj_forward(self.model, self.data)

    def step(self, joint_velocities: np.ndarray) -> bool:
        """Holds the joint-velocity servo target (rad/s) for one control period of physics; returns False
        when the integration diverged meanwhile (MuJoCo then resets the state: the period's physics is void)."""
        diverged_before = self._divergences()
        self.arm.command_joint_velocities(joint_velocities)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        # mj_step leaves positions-derived quantities one substep behind; sync them with the state.
        mujoco.mj_forward(self.model, self.data)
        return self._divergences() == diverged_before

    def _divergences(self) -> int:
        return sum(int(self.data.warning[warning].number) for warning in _INSTABILITY_WARNINGS)

    def ee_transform(self) -> np.ndarray:
        """4x4 base-frame transform of the end-effector (TCP)."""
        return site_transform(self.data, self.ee_site)

    # ------------------------------------------------------------------ images

    def eye_image(self) -> np.ndarray:
        """The wrist camera's RGB image (image_size, image_size, 3), uint8."""
        if self._image_renderer is None:
            self._image_renderer = mujoco.Renderer(self.model, self.image_size, self.image_size)
        self._image_renderer.update_scene(self.data, camera=self.eye_camera)
        return self._image_renderer.render()

    def third_person_image(self, size: tuple[int, int]) -> np.ndarray:
        """A frame (height, width, 3) of the fixed third-person camera, for videos."""
        if self._video_renderer is None or (self._video_renderer.height, self._video_renderer.width) != size:
            if self._video_renderer is not None:
                self._video_renderer.close()
            self._video_renderer = mujoco.Renderer(self.model, *size)
        self._video_renderer.update_scene(self.data, camera="third_person")
        return self._video_renderer.render()

    def hole_in_view(self, margin: float) -> bool:
        """Whether the hole entrance lies within ``margin`` of the wrist camera's half field of view."""
        data = self.data
        camera_rotation = data.cam_xmat[self.eye_camera].reshape(3, 3)
        in_camera = camera_rotation.T @ (data.site_xpos[self.hole_site] - data.cam_xpos[self.eye_camera])
        depth = -in_camera[2]  # cameras look along -z
        if depth <= 0:
            return False
        half_fov = np.tan(np.deg2rad(self.model.cam_fovy[self.eye_camera]) / 2) * margin
        return abs(in_camera[0] / depth) < half_fov and abs(in_camera[1] / depth) < half_fov

    def close(self) -> None:
        """Releases the renderers."""
        for renderer in (self._image_renderer, self._video_renderer):
            if renderer is not None:
                renderer.close()
        self._image_renderer = self._video_renderer = None

    # ------------------------------------------------------------------ ground truth

    def ground_truth(self) -> dict[str, Any]:
        """What only the simulator knows: the target's relative pose, the peg's place in the hole, contacts.

        Keys: ``relative_pose`` (6,) of the target seen from the end-effector (position in m, rotation
        vector in rad), ``insertion_depth``, ``lateral_error``, ``tilt_error``, ``contact``,
        ``peg_contact``, ``penetration``; the env's class docstring explains each. The *target* is the
        end-effector pose at which the peg, as grasped, stands aligned at the hole entrance.
        """
        data = self.data
        ee_p, tip_p, hole_p = (data.site_xpos[i] for i in (self.ee_site, self.tip_site, self.hole_site))
        ee_r, tip_r, hole_r = (data.site_xmat[i].reshape(3, 3) for i in (self.ee_site, self.tip_site, self.hole_site))
        # Target end-effector pose: hole @ inv(tip_in_ee) with tip_in_ee = inv(ee) @ tip; then seen from ee:
        # R = ee_r^T hole_r tip_r^T ee_r,  p = ee_r^T (hole_p + hole_r tip_r^T (ee_p - tip_p) - ee_p).
        hole_from_tip = hole_r @ tip_r.T
        relative_rotation = ee_r.T @ hole_from_tip @ ee_r
        relative_position = ee_r.T @ (hole_p + hole_from_tip @ (ee_p - tip_p) - ee_p)
        tip_in_hole = hole_r.T @ (tip_p - hole_p)

        contact, peg_contact, penetration = False, False, 0.0
        if data.ncon:
            geoms = data.contact.geom[: data.ncon]
            contact = bool(np.any(self._robot_geoms[geoms]))
            peg_contact = bool(np.any(geoms == self._peg_geom))
            penetration = float(max(0.0, -data.contact.dist[: data.ncon].min()))
        return {
            "relative_pose": np.concatenate([relative_position, transforms.rotation_to_rotvec(relative_rotation)]),
            "insertion_depth": float(tip_in_hole[2]),
            "lateral_error": float(np.hypot(tip_in_hole[0], tip_in_hole[1])),
            "tilt_error": float(np.arccos(np.clip(tip_r[:, 2] @ hole_r[:, 2], -1.0, 1.0))),
            "contact": contact,
            "peg_contact": peg_contact,
            "penetration": penetration,
        }

    def is_inserted(self, success_depth: float, success_tilt: float, truth: dict[str, Any] | None = None) -> bool:
        """Whether the peg is in the hole to ``success_depth`` (m), within the clearance and aligned to
        ``success_tilt`` (rad): the task's success (from ``truth``, :meth:`ground_truth` of now, if given)."""
        truth = self.ground_truth() if truth is None else truth
        return bool(
            truth["insertion_depth"] >= success_depth
            and truth["lateral_error"] <= self.scene.clearance
            and truth["tilt_error"] <= success_tilt
        )

    def target_transform(self) -> np.ndarray:
        """4x4 base-frame end-effector pose at which the peg, as grasped now, stands aligned at the hole."""
        tip_in_ee = transforms.invert(self.ee_transform()) @ site_transform(self.data, self.tip_site)
        return site_transform(self.data, self.hole_site) @ transforms.invert(tip_in_ee)
