"""The scene: published Panda figures, the slot's geometry, and the kinematics helpers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cfpred.sim import transforms
from cfpred.sim.kinematics import PandaKinematics, damped_pinv
from cfpred.sim.robot import JOINT_TORQUE_LIMITS
from cfpred.sim.scene import SceneConfig, build_model


def test_ready_pose_tcp_matches_franka() -> None:
    """Franka's ready pose puts the TCP 0.307 m ahead and 0.487 m above the base, pointing down."""
    kinematics = PandaKinematics()
    ee = kinematics.ee_transform(kinematics.ready_pose)
    np.testing.assert_allclose(ee[:3, 3], [0.30689, 0.0, 0.48688], atol=1e-4)
    np.testing.assert_allclose(ee[:3, 2], [0, 0, -1], atol=1e-6)


def test_link_masses_are_the_published_ones() -> None:
    model = build_model()
    masses = {model.body(i).name: model.body_mass[i] for i in range(model.nbody)}
    # franka_ros inertial.yaml (Gaz et al. 2019)
    assert masses["link1"] == pytest.approx(4.970684)
    assert masses["link4"] == pytest.approx(3.587895)
    assert masses["link7"] == pytest.approx(0.735522)


def test_actuators_respect_franka_torque_limits() -> None:
    model = build_model()
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], JOINT_TORQUE_LIMITS)
    assert np.all(model.actuator_forcelimited)


def _surface_height(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float) -> float:
    """Height of the first environment surface under (x, y), by a ray cast straight down."""
    geom = np.zeros(1, np.int32)
    distance = mujoco.mj_ray(model, data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
    return 1.0 - distance


@pytest.mark.parametrize("chamfer", [0.0, 0.005])
def test_hole_has_the_configured_clearance_depth_and_chamfer(chamfer: float) -> None:
    config = SceneConfig(chamfer=chamfer)
    model = build_model(config)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    inner = "slot_lip" if chamfer else "slot_wall"
    px, nx = data.geom(f"{inner}_px"), data.geom(f"{inner}_nx")
    gap = (px.xpos[0] - model.geom(f"{inner}_px").size[0]) - (nx.xpos[0] + model.geom(f"{inner}_nx").size[0])
    assert gap == pytest.approx(config.peg_width + config.clearance)
    assert 0.001 <= config.clearance <= 0.002
    assert config.hole_depth >= 0.03
    assert data.site("hole_entrance").xpos[2] == pytest.approx(config.slot_height)
    centre, half_hole, top = data.body("slot").xpos, config.hole_width / 2, config.slot_height
    # The bevel rises at 45 degrees from the hole's edge to the top, on every side and across the corners.
    for fraction in (0.2, 0.5, 0.8) if chamfer else ():
        radial = half_hole + fraction * chamfer
        expected = top - chamfer + fraction * chamfer
        for x, y in ((radial, 0.0), (-radial, 0.003), (0.0, radial), (0.004, -radial), (radial, radial)):
            assert _surface_height(model, data, centre[0] + x, centre[1] + y) == pytest.approx(expected, abs=1e-6)
    assert _surface_height(model, data, centre[0] + half_hole + chamfer + 0.002, centre[1]) == pytest.approx(top)
    assert _surface_height(model, data, centre[0], centre[1]) < top - config.hole_depth + 0.002  # the open hole


def test_peg_does_not_collide_with_the_hand() -> None:
    model = build_model()
    peg = model.geom("peg")
    finger = model.geom("left_finger")
    assert not (peg.contype & finger.conaffinity or finger.contype & peg.conaffinity)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"clearance": -0.001}, "clearance"),
        ({"timestep": 0.0}, "timestep"),
        ({"slot_width": 0.03}, "slot_width"),
        ({"chamfer": 0.03}, "chamfer"),
        ({"chamfer": float("nan")}, "chamfer"),
        ({"friction": 0.0}, "friction"),
    ],
)
def test_bad_scene_config_raises(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        SceneConfig(**kwargs)


def test_rotation_vector_round_trip() -> None:
    rotvec = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(transforms.rotation_to_rotvec(transforms.rotvec_to_rotation(rotvec)), rotvec)
    transform = transforms.homogeneous(np.array([1.0, 2, 3]), transforms.rotvec_to_rotation(rotvec))
    np.testing.assert_allclose(transforms.invert(transform) @ transform, np.eye(4), atol=1e-12)


def test_damped_pinv_approaches_pinv_for_small_damping() -> None:
    jacobian = np.random.default_rng(0).normal(size=(6, 7))
    np.testing.assert_allclose(damped_pinv(jacobian, 1e-6), np.linalg.pinv(jacobian), atol=1e-6)


def test_jacobian_matches_finite_differences() -> None:
    kinematics = PandaKinematics()
    q = kinematics.ready_pose + 0.1
    _, jacobian = kinematics.ee_transform_and_jacobian(q)
    eps = 1e-6
    for joint in range(7):
        dq = np.zeros(7)
        dq[joint] = eps
        delta = (kinematics.ee_transform(q + dq)[:3, 3] - kinematics.ee_transform(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(delta, jacobian[:3, joint], atol=1e-6)
