"""The grasp bench: the fingers close on a fed peg, square it up and keep the grasp a layout names, or close
on nothing when the peg is out of their reach."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.robot.gripper import GRASP_FORCE, GRASP_SPEED, HAND_OPENING
from cfpred.sim.grasping import FedPeg, GraspBench
from cfpred.sim.scene import SceneConfig

SCENE = SceneConfig()


@pytest.fixture(scope="module")
def bench() -> GraspBench:
    return GraspBench(SCENE, HAND_OPENING, GRASP_SPEED, GRASP_FORCE)


def test_the_fingers_stop_at_the_peg_and_keep_its_offset_and_tilt(bench: GraspBench) -> None:
    for offset, tilt in ((0.0, 0.0), (0.01, 0.087), (-0.008, -0.05)):
        outcome = bench.grasp(FedPeg(offset=offset, tilt=tilt))
        assert outcome.width == pytest.approx(SCENE.peg_width, abs=1e-3)  # the pads press into it a little
        assert outcome.offset == pytest.approx(offset, abs=1e-4)  # hung under gravity, it does not slip
        assert outcome.tilt == pytest.approx(tilt, abs=1e-3)
        np.testing.assert_allclose(outcome.residual, 0.0, atol=1e-5)


def test_the_pads_square_up_a_misplaced_peg(bench: GraspBench) -> None:
    fed = FedPeg(offset=0.004, tilt=0.03, shift=-0.003, roll=0.035, yaw=-0.035)
    outcome = bench.grasp(fed)
    shift, across, roll, yaw = outcome.residual
    # Centred between the pads, its faces all but flat on them (a few tenths of a mm, of a degree, are left
    # where friction holds them): what the layout cannot say is gone.
    assert abs(shift) < 1e-4 and abs(across) < 1e-3 and abs(roll) < 3e-3 and abs(yaw) < 3e-3
    assert abs(fed.roll) > 10 * abs(roll) and abs(fed.yaw) > 10 * abs(yaw)
    # What it keeps is near the fed grasp but the fingers' own: squaring it up turns and shifts it a little.
    assert outcome.offset == pytest.approx(fed.offset, abs=1e-3)
    assert outcome.tilt == pytest.approx(fed.tilt, abs=0.03)
    assert outcome.tilt != pytest.approx(fed.tilt, abs=1e-4)
    assert outcome.width == pytest.approx(SCENE.peg_width, abs=1e-3)


def test_a_peg_out_of_reach_leaves_the_fingers_closed_on_nothing(bench: GraspBench) -> None:
    outcome = bench.grasp(FedPeg(offset=0.0, tilt=0.0, shift=HAND_OPENING))
    assert outcome.width < SCENE.peg_width / 2


def test_a_grasp_is_a_function_of_the_fed_pose(bench: GraspBench) -> None:
    fed = FedPeg(offset=-0.005, tilt=0.02, shift=0.002, roll=-0.03, yaw=0.05)
    assert bench.grasp(fed) == bench.grasp(fed)  # the bench starts each grasp from a reset state


def test_settings_the_fingers_cannot_have_are_refused() -> None:
    with pytest.raises(ValueError, match="does not fit between fingers opening 0.015 m"):
        GraspBench(SCENE, 0.015, GRASP_SPEED, GRASP_FORCE)
    with pytest.raises(ValueError, match="force must be a positive finite number"):
        GraspBench(SCENE, HAND_OPENING, GRASP_SPEED, float("nan"))
