"""The taught target's file: round trip, the relative pose's convention, and damaged files refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cfpred.robot.target import TargetError, TaughtTarget
from cfpred.sim import transforms


def _target() -> TaughtTarget:
    rotation = transforms.rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi)  # pointing down
    pose = transforms.homogeneous(np.array([0.5, 0.05, 0.1]), rotation)
    return TaughtTarget(pose, np.linspace(-1, 1, 7), "simulated")


def test_a_saved_target_loads_equal(tmp_path: Path) -> None:
    target = _target()
    target.save(tmp_path / "target.json")
    loaded = TaughtTarget.load(tmp_path / "target.json")
    np.testing.assert_array_equal(loaded.pose, target.pose)
    np.testing.assert_array_equal(loaded.joints, target.joints)
    assert loaded.robot == "simulated"


def test_the_relative_pose_is_the_target_seen_from_the_end_effector() -> None:
    target = _target()
    np.testing.assert_allclose(target.relative_to(target.pose), 0.0, atol=1e-12)
    above = target.pose.copy()
    above[2, 3] += 0.1  # 10 cm above: the EE's z axis points down, so the target is 10 cm ahead along +z
    np.testing.assert_allclose(target.relative_to(above), [0, 0, 0.1, 0, 0, 0], atol=1e-12)


def test_a_missing_edited_or_damaged_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "target.json"
    with pytest.raises(TargetError, match="cfpred robot teach"):
        TaughtTarget.load(path)
    _target().save(path)
    value = json.loads(path.read_text())
    value["pose"][0][3] += 0.01
    path.write_text(json.dumps(value))
    with pytest.raises(TargetError, match="edited or damaged"):
        TaughtTarget.load(path)
    path.write_bytes(b"\x00\xff garbage")
    with pytest.raises(TargetError, match="not a taught target"):
        TaughtTarget.load(path)


def test_a_pose_that_is_not_rigid_is_refused() -> None:
    with pytest.raises(TargetError, match="rigid"):
        TaughtTarget(np.diag([2.0, 1.0, 1.0, 1.0]), np.zeros(7), "simulated")
    with pytest.raises(TargetError, match="7 finite"):
        TaughtTarget(np.eye(4), np.zeros(6), "simulated")


def test_a_franka_cell_moves_the_target_for_its_grasp_only_when_it_knows_the_pegs_geometry() -> None:
    from cfpred.robot.cells import FrankaCell
    from cfpred.robot.target import GraspGeometry
    from cfpred.robot.workcell import SimulatedWorkcell

    workcell = SimulatedWorkcell(seed=0)
    taught = workcell.teach()
    geometry = GraspGeometry(hold=0.0, tip=0.05)
    try:
        cell = FrankaCell(workcell.driver, workcell.camera, ask=lambda _: None, grasp_geometry=geometry)
        grasp = cell.regrasp(np.random.default_rng(0))
        moved = cell.grasp_target(taught)
        np.testing.assert_allclose(moved.pose, taught.at_grasp(grasp.offset, grasp.tilt, geometry).pose)
        # The peg's tip, as re-grasped, at the moved target is where the taught grasp's tip was at the taught one.
        tip_now = moved.pose @ geometry.tip_in_end_effector(grasp.offset, grasp.tilt)
        np.testing.assert_allclose(tip_now, taught.pose @ geometry.tip_in_end_effector(0.0, 0.0), atol=1e-12)
        with pytest.raises(ValueError, match="does not know where the fingers hold the peg"):
            FrankaCell(workcell.driver, workcell.camera, ask=lambda _: None).grasp_target(taught)
    finally:
        workcell.close()
