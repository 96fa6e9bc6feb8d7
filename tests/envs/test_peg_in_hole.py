"""Behaviour of the peg-in-hole env: API, determinism, dynamics, contact, save/restore, bad input."""

from __future__ import annotations

import inspect
import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cfpred
from cfpred.controllers import PBVSController, RandomController
from cfpred.envs import ENV_IDS, MAX_EPISODE_STEPS
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.sim.kinematics import PandaKinematics, damped_pinv
from cfpred.sim.world import CONTROL_DT


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_env_makes_with_time_limit(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    env.close()


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")  # torques are unbounded
def test_gymnasium_check_env_passes(env: PegInHoleEnv) -> None:
    check_env(env, skip_render_check=True)


def test_control_period_is_exactly_one_thirtieth(env: PegInHoleEnv) -> None:
    assert env.frame_skip * env.model.opt.timestep == pytest.approx(CONTROL_DT, abs=1e-12)
    assert 1 / env.model.opt.timestep >= 500


def _documented_table(doc: str, heading: str) -> list[list[str]]:
    section = doc.split(f"## {heading}")[1].split("##")[0]
    rows = [line.strip().strip("|").split("|") for line in section.splitlines() if line.strip().startswith("|")]
    return [[cell.strip() for cell in row] for row in rows[2:]]


def test_documented_observation_table_matches_spaces(env: PegInHoleEnv) -> None:
    rows = _documented_table(PegInHoleEnv.__doc__, "Observation Space")
    documented = {key: (shape, dtype) for key, shape, dtype, _ in rows}
    assert set(documented) == set(env.observation_space.spaces)
    for key, space in env.observation_space.spaces.items():
        shape, dtype = documented[key]
        assert eval(shape, {"image_size": env.image_size}) == space.shape
        assert dtype == space.dtype.name


def test_documented_arguments_match_constructor_defaults() -> None:
    rows = _documented_table(PegInHoleEnv.__doc__, "Arguments")
    parameters = inspect.signature(PegInHoleEnv.__init__).parameters
    documented = {name: default for name, default, _ in rows}
    assert set(documented) == set(parameters) - {"self"}
    for name, default in documented.items():
        actual = parameters[name].default
        if isinstance(actual, (int, float, bool, str, tuple)) or actual is None:
            assert eval(default) == actual, name
        else:
            assert default == f"{type(actual).__name__}()", name


def test_documented_info_keys_match_info(env: PegInHoleEnv) -> None:
    documented = {row[0] for row in _documented_table(PegInHoleEnv.__doc__, "Info")}
    _, info = env.reset(seed=0)
    assert documented - {"physics_unstable"} == set(info)  # a reset has no physics step to diverge
    assert info["relative_pose"].shape == (6,)
    assert documented == set(env.step(np.zeros(7))[4])


def test_diverged_physics_truncates_the_step_with_a_warning(env_no_image: PegInHoleEnv, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning
    env_no_image.reset(seed=0)
    env_no_image.data.qvel[:7] = 1e12  # what a diverging integration looks like to MuJoCo
    with pytest.warns(RuntimeWarning, match="physics diverged"):
        _, reward, terminated, truncated, info = env_no_image.step(np.zeros(7))
    assert truncated and not terminated and reward == 0.0 and info["physics_unstable"]
    with pytest.raises(RuntimeError, match="reset"):
        env_no_image.step(np.zeros(7))
    env_no_image.reset(seed=1)
    assert not env_no_image.step(np.zeros(7))[4]["physics_unstable"]


def test_same_seed_same_observations_for_fixed_actions() -> None:
    actions = np.random.default_rng(1).uniform(-1, 1, (15, 7)).astype(np.float32)
    runs = []
    for _ in range(2):
        env = PegInHoleEnv()
        observations = [env.reset(seed=7)[0]]
        observations += [env.step(action)[0] for action in actions]
        runs.append(observations)
        env.close()
    for first, second in zip(*runs):
        for key in first:
            np.testing.assert_array_equal(first[key], second[key])


def test_different_seeds_randomise_slot_grasp_and_joints(env_no_image: PegInHoleEnv) -> None:
    layouts, joints = [], []
    for seed in range(5):
        observation, _ = env_no_image.reset(seed=seed)
        layouts.append(env_no_image.layout)
        joints.append(observation["joints"])
    assert len({tuple(layout.slot_position) for layout in layouts}) == 5
    assert len({layout.grasp_offset for layout in layouts}) == 5
    assert np.min(np.ptp(np.array(joints), axis=0)) > 0.01


def test_start_state_within_documented_ranges(env_no_image: PegInHoleEnv) -> None:
    for seed in range(10):
        _, info = env_no_image.reset(seed=seed)
        tip = env_no_image.data.site("peg_tip").xpos
        hole = env_no_image.data.site("hole_entrance").xpos
        assert 0.05 - 1e-3 <= np.linalg.norm(tip - hole) <= 0.2 + 1e-3
        assert env_no_image.world.hole_in_view(margin=0.8)
        assert env_no_image.data.ncon == 0
        assert not info["is_success"]


def test_fixed_slot_stays_put() -> None:
    env = PegInHoleEnv(observe_image=False, randomize_slot=False)
    positions = set()
    for seed in range(3):
        env.reset(seed=seed)
        positions.add(tuple(env.layout.slot_position))
    assert positions == {(0.525, 0.0, 0.0)}
    env.close()


def test_commanded_joint_velocities_are_tracked_in_free_space(env_no_image: PegInHoleEnv) -> None:
    env_no_image.reset(seed=3)
    action = np.array([0.2, -0.2, 0.2, 0.2, -0.3, 0.3, 0.3], dtype=np.float32)
    env_no_image.step(action)  # let the servo settle from rest
    before = env_no_image.arm.joint_positions
    observation, *_, info = env_no_image.step(action)
    assert not info["contact"]
    measured = (observation["joints"] - before) / CONTROL_DT
    np.testing.assert_allclose(measured, action * env_no_image.velocity_scale, rtol=0.05, atol=0.01)


def _descend(env: PegInHoleEnv, speed: float, steps: int, lateral: tuple[float, float] = (0.0, 0.0)) -> list[dict]:
    """Moves the end-effector straight down (plus a lateral velocity) with Jacobian control."""
    kinematics = PandaKinematics()
    infos, observations = [], []
    observation = env._observation()
    for _ in range(steps):
        _, jacobian = kinematics.ee_transform_and_jacobian(observation["joints"].astype(float))
        twist = np.array([lateral[0], lateral[1], -speed, 0, 0, 0])
        action = damped_pinv(jacobian, 0.02) @ twist / env.velocity_scale
        action = action / max(1.0, np.abs(action).max())
        observation, _, _, _, info = env.step(action.astype(np.float32))
        infos.append(info)
        observations.append(observation)
    return list(zip(observations, infos))


def test_torques_zero_in_free_motion_and_rise_on_contact(env_no_image: PegInHoleEnv) -> None:
    env_no_image.reset(seed=5)
    free = _descend(env_no_image, speed=0.05, steps=3)
    for observation, info in free:
        assert not info["contact"]
        np.testing.assert_allclose(observation["torques"], 0.0, atol=1e-9)
    pressed = _descend(env_no_image, speed=0.2, steps=60)
    touching = [(o, i) for o, i in pressed if i["peg_contact"]]
    assert touching, "the peg never touched the slot or the table"
    assert max(np.linalg.norm(o["torques"]) for o, _ in touching) > 2.0


def test_peg_does_not_sink_into_slot_at_full_speed(env_no_image: PegInHoleEnv) -> None:
    """Drive the peg down onto the slot block's top at the highest speed; check every physics substep."""
    env_no_image.reset(seed=11)
    kinematics = PandaKinematics()
    model, data = env_no_image.model, env_no_image.data
    deepest = 0.0
    touched = False
    for _ in range(40):
        _, jacobian = kinematics.ee_transform_and_jacobian(env_no_image.arm.joint_positions)
        action = damped_pinv(jacobian, 0.02) @ np.array([0.003, 0.003, -1.0, 0, 0, 0])
        action = action / np.abs(action / env_no_image.velocity_scale).max()  # full speed on the fastest joint
        env_no_image.arm.command_joint_velocities(action)
        for _ in range(env_no_image.frame_skip):
            mujoco.mj_step(model, data)
            if data.ncon:
                touched = True
                deepest = max(deepest, -float(data.contact.dist[: data.ncon].min()))
    assert touched
    assert deepest < 1e-3


def test_random_actions_produce_no_nan_and_no_penetration(env: PegInHoleEnv) -> None:
    controller = RandomController(seed=0)
    observation, info = env.reset(seed=0)
    deepest = 0.0
    for step in range(1000):
        action, log_prob = controller.act(observation, info)
        observation, _, terminated, _, info = env.step(action)
        assert np.isfinite(log_prob)
        assert all(np.all(np.isfinite(value)) for value in observation.values())
        assert env.observation_space.contains(observation), step
        deepest = max(deepest, info["penetration"])
        if terminated or step % 100 == 99:
            observation, info = env.reset()
    assert deepest < 1e-3


def test_save_restore_reproduces_next_steps_exactly(env: PegInHoleEnv) -> None:
    actions = np.random.default_rng(2).uniform(-1, 1, (12, 7)).astype(np.float32)
    env.reset(seed=4)
    for action in actions[:4]:
        env.step(action)
    state = env.get_state()
    first = [env.step(action) for action in actions[4:]]
    env.reset(seed=99)  # a different episode: slot, grasp and arm all move
    env.set_state(state)
    second = [env.step(action) for action in actions[4:]]
    for (obs_a, rew_a, term_a, _, info_a), (obs_b, rew_b, term_b, _, info_b) in zip(first, second):
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
        np.testing.assert_array_equal(info_a["relative_pose"], info_b["relative_pose"])
        assert (rew_a, term_a) == (rew_b, term_b)


def test_pbvs_succeeds_on_a_small_seeded_set(env_no_image: PegInHoleEnv) -> None:
    controller = PBVSController(seed=0)
    successes = 0
    for seed in range(10):
        observation, info = env_no_image.reset(seed=seed)
        controller.reset(seed=seed)
        for _ in range(MAX_EPISODE_STEPS):
            action, _ = controller.act(observation, info)
            observation, reward, terminated, _, info = env_no_image.step(action)
            if terminated:
                assert info["is_success"] and reward == 1.0
                assert info["insertion_depth"] >= env_no_image.success_depth
                break
        successes += info["is_success"]
    assert successes >= 9


def test_relative_pose_is_zero_exactly_at_the_target(env_no_image: PegInHoleEnv) -> None:
    """Placing the end-effector at the target (by IK) zeroes the cumulant and aligns peg tip and hole."""
    from cfpred.sim import transforms
    from cfpred.sim.kinematics import site_transform, solve_ik

    _, info = env_no_image.reset(seed=2)
    data = env_no_image.data
    ee = site_transform(data, env_no_image.world.ee_site)
    relative = transforms.homogeneous(
        info["relative_pose"][:3], transforms.rotvec_to_rotation(info["relative_pose"][3:])
    )
    result = solve_ik(
        env_no_image.model,
        data,
        env_no_image.world.ee_site,
        ee @ relative,
        env_no_image.arm.joint_positions,
        env_no_image.arm.joint_positions,
    )
    assert result.converged(1e-4, 1e-3)
    mujoco.mj_forward(env_no_image.model, data)
    info = env_no_image._info()
    assert np.linalg.norm(info["relative_pose"]) < 1e-3
    np.testing.assert_allclose(data.site("peg_tip").xpos, data.site("hole_entrance").xpos, atol=2e-4)


@pytest.mark.parametrize(
    "bad_action, message",
    [
        (np.zeros(6, np.float32), "shape"),
        (np.array([0, 0, np.nan, 0, 0, 0, 0], np.float32), "finite"),
        (np.array([0, 0, np.inf, 0, 0, 0, 0], np.float32), "finite"),
        (np.array([0, 0, 1j, 0, 0, 0, 0]), "real"),
    ],
)
def test_bad_actions_raise_and_leave_the_simulation_untouched(env: PegInHoleEnv, bad_action, message) -> None:
    env.reset(seed=0)
    before = env.get_state()
    with pytest.raises(ValueError, match=message):
        env.step(bad_action)
    np.testing.assert_array_equal(env.get_state(), before)


def test_out_of_range_actions_are_clipped(env_no_image: PegInHoleEnv) -> None:
    env_no_image.reset(seed=0)
    observation, *_ = env_no_image.step(np.full(7, 5.0, np.float32))
    np.testing.assert_array_equal(observation["prev_action"], np.ones(7, np.float32))


def test_step_before_reset_is_refused() -> None:
    env = PegInHoleEnv(observe_image=False)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(7, np.float32))


def test_bad_state_is_refused(env_no_image: PegInHoleEnv) -> None:
    env_no_image.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env_no_image.set_state(np.zeros(3))
    state = env_no_image.get_state()
    state[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        env_no_image.set_state(state)
    state = env_no_image.get_state()
    state[-1] = 1.5
    with pytest.raises(ValueError, match=r"previous action must lie in the action box \[-1, 1\]"):
        env_no_image.set_state(state)


def test_stepping_on_after_success_is_refused_until_a_reset(env_no_image: PegInHoleEnv) -> None:
    from cfpred.controllers import make_controller

    controller = make_controller("pbvs")
    for seed in range(6):
        observation, info = env_no_image.reset(seed=seed)
        controller.reset(seed=seed)
        for _ in range(100):
            observation, _, terminated, _, info = env_no_image.step(controller.act(observation, info)[0])
            if terminated:
                break
        if terminated:
            break
    assert terminated
    with pytest.raises(RuntimeError, match="episode ended"):
        env_no_image.step(np.zeros(7, np.float32))
    env_no_image.set_state(env_no_image.get_state())  # a restored state may be stepped from
    env_no_image.reset(seed=0)
    env_no_image.step(np.zeros(7, np.float32))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"image_size": 512}, "image_size"),
        ({"image_size": 8}, "image_size"),
        ({"max_joint_velocity": -1.0}, "max_joint_velocity"),
        ({"slot_x_range": (0.6, 0.4)}, "slot_x_range"),
        ({"slot_yaw_range": (-2.0, 0.0)}, "slot_yaw_range"),
        ({"success_depth": 1.0}, "success_depth"),
        ({"render_mode": "human"}, "render_mode"),
        ({"start_tilt_max": 2.0}, "start_tilt_max"),
    ],
)
def test_bad_constructor_arguments_raise_clear_errors(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        PegInHoleEnv(**kwargs)


def test_image_size_up_to_paper_resolution() -> None:
    env = PegInHoleEnv(image_size=256)
    observation, _ = env.reset(seed=0)
    assert observation["image"].shape == (256, 256, 3)
    assert observation["image"].std() > 5  # a real picture, not a blank frame
    env.close()


def test_render_third_person() -> None:
    env = PegInHoleEnv(render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 5
    env.close()


def test_package_import_registers_envs() -> None:
    assert set(cfpred.ENV_IDS) <= set(gym.registry)
    assert re.fullmatch(r"\d+\.\d+\.\d+", cfpred.__version__)
