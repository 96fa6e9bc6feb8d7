"""The Franka cell's grasp change with a hand that closes on nothing (franky-sim's fingers always reach the
commanded width: there is no peg to miss): asked again, then a one-line fault. The config takes a grasp width
for the Franka only."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.rl.config import PolicyTrainConfig
from cfpred.robot.cells import GRASP_TRIES, FrankaCell
from cfpred.robot.driver import RobotFault


class _EmptyHand:
    """A gripper whose fingers close on nothing (what the cell reads of :class:`FrankaGripper`)."""

    width, finger_width = 0.02, 0.0

    def __init__(self) -> None:
        self.opened = self.grasps = 0

    def open(self) -> None:
        self.opened += 1

    def grasp(self) -> bool:
        self.grasps += 1
        return False


class _HeldArm:
    def __init__(self) -> None:
        self.stops = 0

    def stop(self) -> None:
        self.stops += 1


def test_a_hand_that_closes_on_nothing_is_asked_again_then_a_fault() -> None:
    asked: list[str] = []
    hand = _EmptyHand()
    cell = FrankaCell(_HeldArm(), camera=None, ask=asked.append, gripper=hand)  # type: ignore[arg-type]
    with pytest.raises(RobotFault, match=rf"the gripper closed on nothing {GRASP_TRIES} times .*\(--grasp-width\)"):
        cell.regrasp(np.random.default_rng(0))
    assert len(asked) == hand.opened == hand.grasps == GRASP_TRIES and cell.driver.stops == 1
    assert cell.grasp.offset == 0.0  # the grasp it had stays the cell's


def test_a_grasp_width_is_the_frankas() -> None:
    with pytest.raises(ValueError, match=r"grasp_width is the peg's width .* \(--robot franka\)"):
        PolicyTrainConfig(gvf="g", robot="simulated", target="t", success_classifiers="c", grasp_width=0.02)
    with pytest.raises(ValueError, match="under the Franka Hand's 0.08 m opening"):
        PolicyTrainConfig(gvf="g", robot="franka", robot_host="h", target="t", success_classifiers="c", grasp_width=0.1)
