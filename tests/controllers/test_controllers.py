"""Controllers: the random one is temporally correlated (or i.i.d.), both seeded, both with log-densities."""

from __future__ import annotations

import numpy as np
import pytest

from cfpred.controllers import ControllerSettings, HandoverController, PBVSController, RandomController, make_controller
from cfpred.envs.peg_in_hole import PegInHoleEnv


def _actions(env: PegInHoleEnv, controller, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    observation, info = env.reset(seed=seed)
    controller.reset(seed=seed)
    actions, log_probs = [], []
    for _ in range(steps):
        action, log_prob = controller.act(observation, info)
        observation, _, terminated, _, info = env.step(action)
        actions.append(action)
        log_probs.append(log_prob)
        if terminated:
            break
    return np.array(actions), np.array(log_probs)


def test_random_controller_keeps_doing_what_it_did(env_no_image: PegInHoleEnv) -> None:
    actions, log_probs = _actions(env_no_image, RandomController(), 200, seed=0)
    steps = np.linalg.norm(np.diff(actions, axis=0), axis=1)
    assert np.median(steps) < 0.3  # mostly a small perturbation of the previous action
    assert np.max(steps) > 0.5  # now and then a fresh draw
    assert np.all(np.isfinite(log_probs))


def test_iid_random_controller_is_uncorrelated(env_no_image: PegInHoleEnv) -> None:
    actions, log_probs = _actions(env_no_image, RandomController(iid=True), 200, seed=0)
    correlation = np.corrcoef(actions[:-1, 0], actions[1:, 0])[0, 1]
    assert abs(correlation) < 0.2
    np.testing.assert_allclose(log_probs, -7 * np.log(2))


def test_controllers_are_deterministic_given_a_seed(env_no_image: PegInHoleEnv) -> None:
    for name in ("pbvs", "random"):
        first, _ = _actions(env_no_image, make_controller(name), 20, seed=3)
        second, _ = _actions(env_no_image, make_controller(name), 20, seed=3)
        np.testing.assert_array_equal(first, second)


def test_pbvs_action_density_peaks_at_its_command(env_no_image: PegInHoleEnv) -> None:
    observation, info = env_no_image.reset(seed=0)
    controller = PBVSController(noise_std=0.05)
    distribution = controller.action_distribution(observation, info)
    command = controller.command(observation["joints"].astype(float), info["relative_pose"])
    np.testing.assert_allclose(distribution.mean, command)
    assert np.max(np.abs(command)) <= 1.0 + 1e-12
    assert distribution.log_prob(command) > distribution.log_prob(np.clip(command + 0.1, -1, 1))


def test_pbvs_command_moves_toward_the_target(env_no_image: PegInHoleEnv) -> None:
    observation, info = env_no_image.reset(seed=1)
    start = np.linalg.norm(info["relative_pose"][:3])
    controller = PBVSController(seed=0)
    for _ in range(5):
        action, _ = controller.act(observation, info)
        observation, _, _, _, info = env_no_image.step(action)
    assert np.linalg.norm(info["relative_pose"][:3]) < start


def test_the_factory_builds_the_collections_controllers_with_their_settings() -> None:
    settings = ControllerSettings(pbvs_noise_std=0.03, random_max_action=0.4, handover_steps=(3, 3))
    handover = make_controller("pbvs_then_random", settings)
    assert isinstance(handover, HandoverController) and handover.handover_steps == (3, 3)
    assert handover.first.noise_std == 0.03 and handover.second.max_action == 0.4
    assert make_controller("random").max_action == ControllerSettings().random_max_action


def test_unknown_controller_name_raises() -> None:
    with pytest.raises(ValueError, match="pbvs"):
        make_controller("teleop")  # type: ignore[arg-type]


def test_bad_controller_parameters_raise() -> None:
    with pytest.raises(ValueError, match="noise_std"):
        PBVSController(noise_std=0.0)
    with pytest.raises(ValueError, match="redraw_probability"):
        RandomController(redraw_probability=0.0)


def test_handover_controller_switches_once_at_a_seeded_step(env_no_image: PegInHoleEnv) -> None:
    pbvs, random = PBVSController(noise_std=0.02), RandomController(max_action=0.2)
    controller = HandoverController(pbvs, random, handover_steps=(3, 8))
    observation, info = env_no_image.reset(seed=4)
    controller.reset(seed=4)
    handover = controller.handover
    assert 3 <= handover <= 8
    for step in range(handover + 3):
        expected = (pbvs if step < handover else random).action_distribution(observation, info)
        assert controller.active is (pbvs if step < handover else random)
        action, log_prob = controller.act(observation, info)
        assert log_prob == pytest.approx(expected.log_prob(action))  # the chooser's exact density
        observation, _, _, _, info = env_no_image.step(action)
    draws = set()
    for seed in range(20):
        controller.reset(seed=seed)
        draws.add(controller.handover)
    assert draws <= set(range(3, 9)) and len(draws) > 2
    controller.reset(seed=4)
    assert controller.handover == handover and controller.step == 0


def test_handover_controller_refuses_a_bad_range() -> None:
    with pytest.raises(ValueError, match="handover_steps"):
        HandoverController(PBVSController(), RandomController(), handover_steps=(5, 2))
