"""The taught target: the end-effector pose at which the grasped peg stands aligned at the hole entrance.

On the real robot the user hand-guides the arm there once (``cfpred robot teach``) and cfpred records the
pose from the robot's own kinematics; it is the only thing the real-robot env knows of the slot. The
cumulant of the GVFs is this pose seen from the end-effector. File: ``target.json`` (format 1), the 4x4
pose, the joints at teaching, and a check value so that a hand-edited or damaged file is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.files import write_json
from cfpred.sim import transforms

FORMAT_VERSION = 1


class TargetError(ValueError):
    """A taught-target file is missing, damaged or not a pose."""


@dataclasses.dataclass(frozen=True)
class GraspGeometry:
    """Where the hand holds the peg, in the end-effector frame (z along the approach axis, y the fingers'
    closing axis), at the grasp the target was taught with.

    A grasp change shifts the peg by ``offset`` along z and tilts it by ``tilt`` about y through the point the
    fingers hold (:class:`~cfpred.robot.cells.Grasp`, the simulator's ``EpisodeLayout``).

    Attributes:
        hold: Distance (m) along z from the end-effector to the point the fingers hold.
        tip: Distance (m) along the peg's axis from that point to the peg's tip.
    """

    hold: float
    tip: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.hold) and np.isfinite(self.tip) and self.tip > 0):
            raise ValueError(
                f"a grasp geometry is finite, its tip beyond the held point (tip > 0 m): got hold {self.hold!r}, "
                f"tip {self.tip!r}"
            )

    def tip_in_end_effector(self, offset: float, tilt: float) -> np.ndarray:
        """The 4x4 pose of the peg's tip (z along the peg, away from the hand) in the end-effector frame, with
        the peg ``offset`` (m) along z from the taught grasp and tilted ``tilt`` (rad) about y."""
        hold = transforms.homogeneous(np.array([0.0, 0.0, self.hold + offset]), np.eye(3))
        turn = transforms.homogeneous(np.zeros(3), transforms.rotation_about_axis(np.array([0.0, 1.0, 0.0]), tilt))
        return hold @ turn @ transforms.homogeneous(np.array([0.0, 0.0, self.tip]), np.eye(3))


def _check_value(pose: list[list[float]], joints: list[float]) -> str:
    return hashlib.sha256(json.dumps([pose, joints]).encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class TaughtTarget:
    """A taught target.

    Attributes:
        pose: Base-frame 4x4 end-effector pose at the hole entrance, peg aligned with the hole.
        joints: The joint angles (7,) at which it was taught (a good IK seed near it).
        robot: Which driver taught it (``simulated`` or ``franka``).
    """

    pose: np.ndarray
    joints: np.ndarray
    robot: str

    def __post_init__(self) -> None:
        pose, joints = np.asarray(self.pose, dtype=np.float64), np.asarray(self.joints, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise TargetError(f"a target pose must be a finite 4x4 transform, got shape {pose.shape}")
        rotation = pose[:3, :3]
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or not np.allclose(pose[3], [0, 0, 0, 1]):
            raise TargetError("a target pose must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
        if joints.shape != (7,) or not np.all(np.isfinite(joints)):
            raise TargetError(f"the taught joints must be 7 finite angles, got shape {joints.shape}")
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "joints", joints)

    def relative_to(self, ee_pose: np.ndarray) -> np.ndarray:
        """The target seen from the end-effector at ``ee_pose``: position (m) and rotation vector (rad), (6,).

        The same convention as the simulator's ``info["relative_pose"]``.
        """
        relative = transforms.invert(ee_pose) @ self.pose
        return np.concatenate([relative[:3, 3], transforms.rotation_to_rotvec(relative[:3, :3])])

    def at_grasp(self, offset: float, tilt: float, geometry: GraspGeometry) -> TaughtTarget:
        """The end-effector pose at which the peg, re-grasped ``offset`` (m) along its axis and tilted ``tilt``
        (rad) from the taught grasp, stands where the taught grasp's peg stood: aligned at the hole entrance.

        What the robot's kinematics and a known grasp give without teaching again: the taught pose times the
        taught tip in the end-effector frame times the inverse of the new one (the joints stay the taught ones,
        an IK seed).
        """
        taught_tip = geometry.tip_in_end_effector(0.0, 0.0)
        pose = self.pose @ taught_tip @ transforms.invert(geometry.tip_in_end_effector(offset, tilt))
        return TaughtTarget(pose, self.joints, self.robot)

    def moved_by(self, shift: np.ndarray) -> TaughtTarget:
        """The target of the slot moved by ``shift`` (x, y in the robot's base frame, m; a z entry is ignored):
        the taught pose translated with it, as a slot moved on the table to a known place (a fixture's
        offsets, or the simulated workcell's own move) leaves it; the joints stay the taught ones, an IK seed."""
        shift = np.asarray(shift, dtype=np.float64)
        if shift.shape not in ((2,), (3,)) or not np.all(np.isfinite(shift)):
            raise TargetError(f"a slot displacement is 2 or 3 finite numbers (x, y[, 0]; m), got {shift!r}")
        pose = self.pose.copy()
        pose[:2, 3] += shift[:2]
        return TaughtTarget(pose, self.joints, self.robot)

    def require_robot(self, robot: str) -> TaughtTarget:
        """This target, if it was taught on ``robot``.

        Raises:
            TargetError: it was taught on another robot (a simulated target means nothing to a real arm).
        """
        if self.robot != robot:
            raise TargetError(f"the target was taught on the {self.robot} robot, not the {robot}: teach it there")
        return self

    def save(self, path: Path) -> None:
        """Writes ``path`` whole."""
        pose, joints = self.pose.tolist(), self.joints.tolist()
        write_json(
            path,
            {
                "format_version": FORMAT_VERSION,
                "robot": self.robot,
                "pose": pose,
                "joints": joints,
                "check": _check_value(pose, joints),
            },
        )

    @classmethod
    def load(cls, path: Path | str) -> TaughtTarget:
        """Reads a target written by :meth:`save`.

        Raises:
            TargetError: the file is missing, not JSON, of another format, or its values fail their check.
        """
        path = Path(path)
        if not path.is_file():
            raise TargetError(f"no taught target at {path}: teach one with `cfpred robot teach --out {path}`")
        try:
            value: Any = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise TargetError(f"{path} is not a taught target (not JSON): {error}") from error
        if not isinstance(value, dict) or value.get("format_version") != FORMAT_VERSION:
            raise TargetError(f"{path} is not a taught target of format {FORMAT_VERSION}")
        try:
            pose, joints, robot = value["pose"], value["joints"], str(value["robot"])
        except KeyError as error:
            raise TargetError(f"{path} lacks {error}: teach the target again") from error
        if value.get("check") != _check_value(pose, joints):
            raise TargetError(f"{path} was edited or damaged after teaching (its check value differs): teach again")
        return cls(np.asarray(pose), np.asarray(joints), robot)
