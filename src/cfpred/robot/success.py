"""Success without ground truth: the real robot's terminal reward, from images or from the arm's own pose.

The paper trains two success classifiers independently and counts an episode a success only when both
agree, so that one classifier's false positive does not reward the policy: that detector, a trained model,
is :class:`cfpred.representations.success_classifiers.ClassifierPair`; this module holds what a robot needs
without one, the :class:`SuccessDetector` interface and the kinematic labels.

The classifiers learn from labelled images, and the offline runs that give those images have a label that
needs no camera: with the slot fixed and the peg in the grasp it was taught with, the peg is in the hole
exactly when the end-effector stands ``SUCCESS_DEPTH`` below the taught target (:class:`KinematicSuccess`).
That is true only in those conditions (a moved slot or another grasp breaks it), which are the offline
collection's; online, where the grasp changes, the classifiers decide.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cfpred.robot.driver import RobotReading
from cfpred.robot.target import TaughtTarget
from cfpred.sim import transforms
from cfpred.task import SUCCESS_DEPTH, SUCCESS_TILT

KINEMATIC_LATERAL_TOLERANCE = 0.005
"""m: how far off the taught target's axis the end-effector may be for :class:`KinematicSuccess`. Deep in the
hole the clearance (1.5 mm in the simulated scene) bounds it anyway; the tolerance only absorbs the error
of teaching by hand."""

LABEL_DEPTH = SUCCESS_DEPTH + 0.005
"""Depth beyond the taught target (m) at which the offline runs' kinematic labels call success (``cfpred robot
collect``, ``experiment protocol``): 5 mm past the task's 20 mm. The classifier pair learns from images at the
taught grasp only and misjudges pegs at other grasps by a millimetre or a few (with labels at 20 mm, the pegs it
called after the grasp switch without an insertion were a median 17.6 to 18.8 mm deep); with the margin, such a
call still finds the peg inserted. On the protocol (one offline stage, 4 online seeds per depth), from the grasp
switch on the pair called 0.3 to 3.0 successes per 20k steps without an insertion against 19.7 to 39.0 with labels
at 20 mm, 84 % came at 0.41 to 0.70 robot hours against 0.41 to 0.82, and the last 100 episodes inserted 0.63 to
0.75 against 0.51 to 0.69 (results/protocol, docs/real_robot.md). The paper's labels are human. The hole must be
deeper (the simulated scene's is 40 mm; PBVS drives to 35)."""


def recorded_label_depth(record: Mapping[str, Any]) -> float:
    """The labels' depth that a robot dataset's description or a protocol's figures record (``label_depth``);
    ``SUCCESS_DEPTH`` where they record none: only other depths are written, so every record from before the
    option, all labelled at ``SUCCESS_DEPTH``, keeps its identity."""
    return float(record.get("label_depth", SUCCESS_DEPTH))


class SuccessDetector(Protocol):
    """Says whether the peg is inserted, from the wrist image or the robot's reading at the same instant."""

    @property
    def image_size(self) -> int | None:
        """The side of the images it reads; None when it reads none."""
        ...

    def __call__(self, image: np.ndarray, reading: RobotReading) -> bool:
        """Whether the peg is inserted, given ``image`` (H, W, 3) uint8 and ``reading``."""
        ...


@runtime_checkable
class ScoredDetector(SuccessDetector, Protocol):
    """A detector that also says how sure it is of success: the env logs the least sure frame of each call
    (``info["call_confidence"]``), so that a run's log shows which calls a review of the doubtful ones would
    have put to the operator."""

    def judge(self, image: np.ndarray, reading: RobotReading | None = None) -> tuple[bool, float]:
        """Whether the peg is inserted, and the detector's confidence in success on [0, 1]."""
        ...


class KinematicSuccess:
    """Success from the robot's kinematics: the end-effector ``depth`` beyond the taught target along its
    axis, within ``lateral_tolerance`` of the axis and tilted at most ``tilt`` from it.

    Valid only with the slot where the target was taught and the peg in the taught grasp (the module
    docstring): the offline collection's labels.

    Args:
        target: The taught target (the end-effector's pose with the peg aligned at the hole entrance).
        depth: Insertion depth that counts as success (m; the simulator's ``SUCCESS_DEPTH``).
        lateral_tolerance: Largest distance from the target's axis (m).
        tilt: Largest angle between the end-effector's axis and the target's (rad; ``SUCCESS_TILT``).
    """

    image_size = None

    def __init__(
        self,
        target: TaughtTarget,
        depth: float = SUCCESS_DEPTH,
        lateral_tolerance: float = KINEMATIC_LATERAL_TOLERANCE,
        tilt: float = SUCCESS_TILT,
    ) -> None:
        if not (depth > 0 and lateral_tolerance > 0 and tilt > 0):
            raise ValueError(
                f"depth, lateral tolerance and tilt must be positive, got {depth}, {lateral_tolerance}, {tilt}"
            )
        self.target, self.depth, self.lateral_tolerance, self.tilt = target, depth, lateral_tolerance, tilt

    def insertion(self, ee_pose: np.ndarray) -> tuple[float, float, float]:
        """The end-effector seen from the taught target: depth along its axis (m, positive into the hole),
        distance from the axis (m) and tilt from it (rad)."""
        relative = transforms.invert(self.target.pose) @ ee_pose
        tilt = float(np.arccos(np.clip(relative[2, 2], -1.0, 1.0)))
        return float(relative[2, 3]), float(np.hypot(relative[0, 3], relative[1, 3])), tilt

    def __call__(self, image: np.ndarray, reading: RobotReading) -> bool:
        """Whether ``reading``'s end-effector stands inserted (the image is not read)."""
        depth, lateral, tilt = self.insertion(reading.ee_pose)
        return depth >= self.depth and lateral <= self.lateral_tolerance and tilt <= self.tilt
