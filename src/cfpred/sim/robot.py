"""The Panda inside a compiled scene: ids looked up once, joint-velocity commands, sensed torques."""

from __future__ import annotations

import mujoco
import numpy as np

from cfpred.sim.kinematics import ARM_DOF

JOINT_NAMES = tuple(f"joint{i}" for i in range(1, ARM_DOF + 1))
# Franka Control Interface specification ("Robot and interface specifications"): joint velocity limits.
JOINT_VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
# Same source: joint torque limits (Nm).
JOINT_TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])

_CONTACT_CONSTRAINTS = (
    mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS,
    mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
    mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC,
)


class PandaArm:
    """Reads and commands the arm's joints in a scene built by :mod:`cfpred.sim.scene`."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        self.data = data
        joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in JOINT_NAMES]
        if min(joint_ids) < 0:
            raise ValueError(f"the model lacks one of the Panda joints {JOINT_NAMES}")
        self.qpos_index = model.jnt_qposadr[joint_ids]
        self.dof_index = model.jnt_dofadr[joint_ids]
        self.actuator_index = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in JOINT_NAMES]
        )
        self.joint_limits = model.jnt_range[joint_ids].copy()
        self.ready_pose = model.key_qpos[0, self.qpos_index].copy()
        self._generalised = np.zeros(model.nv)

    @property
    def joint_positions(self) -> np.ndarray:
        """Joint angles (rad), a copy."""
        return self.data.qpos[self.qpos_index].copy()

    def set_joint_positions(self, qpos: np.ndarray) -> None:
        """Places the arm at rest at the given joint angles (call ``mj_forward`` afterwards)."""
        self.data.qpos[self.qpos_index] = qpos
        self.data.qvel[self.dof_index] = 0.0

    def command_joint_velocities(self, qvel: np.ndarray) -> None:
        """Sets the joint velocity servo targets (rad/s)."""
        self.data.ctrl[self.actuator_index] = qvel

    def external_torques(self) -> np.ndarray:
        """Joint torques (Nm) that contacts exert on the arm: the analogue of Franka's tau_ext estimate.

        Computed as J_c^T f_c over the active contact constraints only, so joint-limit forces and the
        servo's own torques are excluded: exactly zero in free motion, non-zero on contact.
        Requires up-to-date constraint forces (after ``mj_forward`` or ``mj_step``).
        """
        data = self.data
        if data.nefc == 0:
            return np.zeros(ARM_DOF)
        contact_rows = np.isin(data.efc_type, _CONTACT_CONSTRAINTS)
        if not contact_rows.any():
            return np.zeros(ARM_DOF)
        forces = np.where(contact_rows, data.efc_force, 0.0)
        mujoco.mj_mulJacTVec(self.model, data, self._generalised, forces)
        return self._generalised[self.dof_index].copy()
