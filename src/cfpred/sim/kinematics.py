"""Differential kinematics of the Panda: Jacobians, damped pseudo-inverse and inverse kinematics.

The functions work on any ``MjModel`` whose first seven joints are the arm's (the robot file alone or
the full scene), so a controller can hold a robot-only model, as it would hold the robot's kinematic
model on real hardware, while the environment solves inverse kinematics on its own scene.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from cfpred.sim import transforms
from cfpred.sim.scene import robot_spec

ARM_DOF = 7


def damped_pinv(jacobian: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares pseudo-inverse J^T (J J^T + damping^2 I)^-1, well-behaved near singularities."""
    rows = jacobian.shape[0]
    return jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping**2 * np.eye(rows), np.eye(rows))


def site_jacobian(model: mujoco.MjModel, data: mujoco.MjData, site_id: int) -> np.ndarray:
    """6 x 7 world-frame Jacobian (linear rows first) of a site w.r.t. the arm joints.

    ``data`` must hold up-to-date kinematics (``mj_kinematics`` and ``mj_comPos``, or ``mj_forward``).
    """
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
    return jac[:, :ARM_DOF]


def site_transform(data: mujoco.MjData, site_id: int) -> np.ndarray:
    """4x4 world transform of a site."""
    return transforms.homogeneous(data.site_xpos[site_id], data.site_xmat[site_id])


@dataclasses.dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        qpos: Arm joint angles reached (7,).
        position_error: Remaining position error of the site (m).
        rotation_error: Remaining rotation error of the site (rad).
    """

    qpos: np.ndarray
    position_error: float
    rotation_error: float

    def converged(self, position_tol: float = 1e-3, rotation_tol: float = 1e-2) -> bool:
        """Whether both errors are within the given tolerances."""
        return self.position_error <= position_tol and self.rotation_error <= rotation_tol


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site_id: int,
    target: np.ndarray,
    q_init: np.ndarray,
    q_rest: np.ndarray,
    iterations: int = 100,
    damping: float = 0.05,
    nullspace_gain: float = 0.2,
) -> IKResult:
    """Damped least-squares inverse kinematics of a site to a 4x4 world target transform.

    A null-space term pulls the solution toward ``q_rest``, which decides the redundant (elbow) degree of
    freedom. Joint limits are respected by clipping each iterate. ``data.qpos`` is overwritten.
    """
    low, high = model.jnt_range[:ARM_DOF, 0], model.jnt_range[:ARM_DOF, 1]
    q = np.clip(np.asarray(q_init, dtype=float), low, high)
    error = np.zeros(6)
    for _ in range(iterations):
        data.qpos[:ARM_DOF] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        current = site_transform(data, site_id)
        error[:3] = target[:3, 3] - current[:3, 3]
        error[3:] = transforms.rotation_to_rotvec(target[:3, :3] @ current[:3, :3].T)
        if np.linalg.norm(error[:3]) < 1e-4 and np.linalg.norm(error[3:]) < 1e-3:
            break
        jacobian = site_jacobian(model, data, site_id)
        pinv = damped_pinv(jacobian, damping)
        # The exact projector: a damped one would leak the posture pull into the task.
        nullspace = np.eye(ARM_DOF) - np.linalg.pinv(jacobian) @ jacobian
        q = np.clip(q + pinv @ error + nullspace @ (nullspace_gain * (q_rest - q)), low, high)
    data.qpos[:ARM_DOF] = q
    mujoco.mj_kinematics(model, data)
    current = site_transform(data, site_id)
    position_error = float(np.linalg.norm(target[:3, 3] - current[:3, 3]))
    rotation_error = float(np.linalg.norm(transforms.rotation_to_rotvec(target[:3, :3] @ current[:3, :3].T)))
    return IKResult(q.copy(), position_error, rotation_error)


class PandaKinematics:
    """Forward and differential kinematics of the robot alone, from its joint angles.

    This is what a controller may know of the robot: its kinematic model, not the scene.
    """

    def __init__(self) -> None:
        self.model = robot_spec().compile()
        self.data = mujoco.MjData(self.model)
        self._ee_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        self.joint_limits = self.model.jnt_range[:ARM_DOF].copy()
        self.ready_pose = self.model.key_qpos[0, :ARM_DOF].copy()

    def _update(self, joints: np.ndarray) -> None:
        self.data.qpos[:ARM_DOF] = joints
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def ee_transform(self, joints: np.ndarray) -> np.ndarray:
        """4x4 base-frame transform of the end-effector (TCP) at the given joint angles."""
        self._update(joints)
        return site_transform(self.data, self._ee_site)

    def ee_transform_and_jacobian(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame end-effector transform (4, 4) and Jacobian (6, 7, linear rows first)."""
        self._update(joints)
        return site_transform(self.data, self._ee_site), site_jacobian(self.model, self.data, self._ee_site)

    def inverse(self, target: np.ndarray, q_init: np.ndarray, q_rest: np.ndarray) -> IKResult:
        """Joint angles that put the end-effector at the 4x4 base-frame ``target`` (:func:`solve_ik`)."""
        return solve_ik(self.model, self.data, self._ee_site, target, q_init=q_init, q_rest=q_rest)
