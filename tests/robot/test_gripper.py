"""A grasp change by a gripper: the Franka cell's with a hand that closes on nothing (franky-sim's fingers
always reach the commanded width: there is no peg to miss), asked again, then a one-line fault; the simulated
workcell's, whose fingers close on the peg it feeds and hold it where they leave it. The config takes a grasp
width for a robot cell."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.rl.config import PolicyTrainConfig
from cfpred.robot.cells import FrankaCell
from cfpred.robot.driver import RobotFault
from cfpred.robot.gripper import GRASP_TRIES
from cfpred.robot.target import TaughtTarget
from cfpred.robot.workcell import SimulatedWorkcell, random_grasp
from cfpred.sim.scene import SceneConfig

PEG_WIDTH = SceneConfig().peg_width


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


def test_the_simulated_workcell_holds_the_peg_where_its_fingers_close_on_it() -> None:
    placed, grasped = SimulatedWorkcell(image_size=32), SimulatedWorkcell(image_size=32, grasp_width=PEG_WIDTH)
    try:
        taught = TaughtTarget(np.eye(4), np.zeros(7), robot="simulated")
        for seed in range(3):
            drawn = random_grasp(placed.layout, np.random.default_rng(seed))
            layout = grasped.regrasp(np.random.default_rng(seed))
            assert placed.regrasp(np.random.default_rng(seed)) == drawn  # placed: the drawn grasp itself
            # Grasped: the drawn grasp as the fingers left the peg fed there (a hand's misplacement, squared up).
            assert layout.grasp_offset == pytest.approx(drawn.grasp_offset, abs=1e-3)
            assert layout.grasp_tilt == pytest.approx(drawn.grasp_tilt, abs=0.03)
            assert (layout.grasp_offset, layout.grasp_tilt) != (drawn.grasp_offset, drawn.grasp_tilt)
            assert grasped.world.model.body_pos[grasped.world.peg_body][2] == pytest.approx(0.1 + layout.grasp_offset)
            # The cell knows the grasp it drew, not what the fingers did: its target follows the drawn one.
            assert grasped.drawn_grasp == (drawn.grasp_offset, drawn.grasp_tilt)
            np.testing.assert_array_equal(grasped.grasp_target(taught).pose, placed.grasp_target(taught).pose)
            assert grasped.regrasp(np.random.default_rng(seed)) == layout  # the same draws, the same grasp
        gripper = grasped.gripper
        assert gripper is not None and gripper.finger_width == pytest.approx(PEG_WIDTH, abs=1e-3)
        back = grasped.nominal_grasp()
        assert abs(back.grasp_offset) < 1e-4 and abs(back.grasp_tilt) < 1e-3 and grasped.drawn_grasp == (0.0, 0.0)
        outcome = gripper.outcome
        assert grasped.nominal_grasp() == back and gripper.outcome is outcome  # there already: no grasp again
    finally:
        placed.close()
        grasped.close()


def test_a_simulated_gripper_told_another_peg_width_closes_on_nothing_it_accepts() -> None:
    cell = SimulatedWorkcell(image_size=32, grasp_width=PEG_WIDTH + 0.01)
    try:
        before = cell.layout
        with pytest.raises(RobotFault, match=rf"closed on nothing {GRASP_TRIES} times \(fingers at 19.\d mm, the peg"):
            cell.regrasp(np.random.default_rng(0))
        assert cell.layout == before and cell.drawn_grasp == (0.0, 0.0)  # the grasp it had stays the cell's
    finally:
        cell.close()


def test_a_grasp_width_is_a_robot_cells() -> None:
    PolicyTrainConfig(gvf="g", robot="simulated", target="t", success_classifiers="c", grasp_width=PEG_WIDTH)
    with pytest.raises(ValueError, match=r"grasp_width is the peg's width .* for a robot cell's gripper \(--robot\)"):
        PolicyTrainConfig(gvf="g", grasp_width=PEG_WIDTH)
    with pytest.raises(ValueError, match="under the Franka Hand's 0.08 m opening"):
        PolicyTrainConfig(gvf="g", robot="franka", robot_host="h", target="t", success_classifiers="c", grasp_width=0.1)
