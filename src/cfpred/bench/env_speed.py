"""Speed of the peg-in-hole env on one core: physics, rendering, env steps, and the ratio to the limit.

The *limit* of an env step is what it cannot avoid: ``frame_skip`` physics steps plus one 84 x 84 render,
each timed alone. The ratio of measured env steps/s to that limit is the env's own overhead (Python,
observation and info assembly); the issue's target is >= 0.85, with >= 400 env steps/s.
"""

from __future__ import annotations

import os
import time
from typing import Any

import mujoco
import numpy as np

from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.tables import format_table
from cfpred.task import PEG_IN_HOLE_ID

RENDER_SIZES = (84, 128, 256)


def pin_to_one_core() -> int:
    """Restricts this process to one CPU (before any renderer starts its threads); returns which."""
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    os.environ.setdefault("LP_NUM_THREADS", "1")  # Mesa's llvmpipe rasteriser threads
    return core


def _random_actions(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # Piecewise-constant random actions, as the random controller would send, to touch the slot sometimes.
    held = rng.uniform(-1, 1, (count // 10 + 1, 7)).astype(np.float32)
    return np.repeat(held, 10, axis=0)[:count]


def _time_env_steps(env: PegInHoleEnv, actions: np.ndarray, seed: int) -> float:
    """Env steps per second over ``actions``, resets excluded."""
    env.reset(seed=seed)
    elapsed = 0.0
    steps_in_episode = 0
    for action in actions:
        start = time.perf_counter()
        _, _, terminated, _, _ = env.step(action)
        elapsed += time.perf_counter() - start
        steps_in_episode += 1
        if terminated or steps_in_episode == 100:
            env.reset()
            steps_in_episode = 0
    return len(actions) / elapsed


def _time_physics(env: PegInHoleEnv, actions: np.ndarray, seed: int) -> tuple[float, list[np.ndarray]]:
    """Seconds per physics step alone along a random trajectory, and the states it visited."""
    env.reset(seed=seed)
    model, data = env.model, env.data
    elapsed, states = 0.0, []
    for index, action in enumerate(actions):
        env.arm.command_joint_velocities(action * env.velocity_scale)
        start = time.perf_counter()
        mujoco.mj_step(model, data, nstep=env.frame_skip)
        elapsed += time.perf_counter() - start
        states.append(env.get_state())
        if index % 100 == 99:
            env.reset()
    return elapsed / (len(actions) * env.frame_skip), states


def _time_render(env: PegInHoleEnv, states: list[np.ndarray], size: int) -> float:
    """Seconds per eye-in-hand frame alone, over the given states (restoring a state is not timed)."""
    renderer = mujoco.Renderer(env.model, size, size)
    try:
        for state in states[:20]:  # warm up: the first frames compile the rasteriser's shaders
            env.set_state(state)
            renderer.update_scene(env.data, camera="eye_in_hand")
            renderer.render()
        elapsed = 0.0
        for state in states:
            env.set_state(state)
            start = time.perf_counter()
            renderer.update_scene(env.data, camera="eye_in_hand")
            renderer.render()
            elapsed += time.perf_counter() - start
        return elapsed / len(states)
    finally:
        renderer.close()


def measure(steps: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Runs every measurement and returns the figures (rates in 1/s, times in s)."""
    core = pin_to_one_core()
    actions = _random_actions(steps, seed)
    with_image, without_image = PegInHoleEnv(), PegInHoleEnv(observe_image=False)
    try:
        physics_step, states = _time_physics(without_image, actions, seed)
        render = {size: _time_render(without_image, states, size) for size in RENDER_SIZES}
        env_with_image = _time_env_steps(with_image, actions[:50], seed)  # warm-up: renderer start-up
        env_with_image = _time_env_steps(with_image, actions, seed)
        env_without_image = _time_env_steps(without_image, actions, seed)
        start = time.perf_counter()
        resets = 20
        for index in range(resets):
            without_image.reset(seed=seed + index)
        reset_time = (time.perf_counter() - start) / resets
    finally:
        with_image.close()
        without_image.close()
    frame_skip = with_image.frame_skip
    limit_with_image = 1.0 / (frame_skip * physics_step + render[84])
    limit_without_image = 1.0 / (frame_skip * physics_step)
    return {
        "core": core,
        "frame_skip": frame_skip,
        "physics_steps_per_s": 1.0 / physics_step,
        "render_fps": {str(size): 1.0 / seconds for size, seconds in render.items()},
        "env_steps_per_s_image": env_with_image,
        "env_steps_per_s_no_image": env_without_image,
        "limit_steps_per_s_image": limit_with_image,
        "limit_steps_per_s_no_image": limit_without_image,
        "ratio_to_limit_image": env_with_image / limit_with_image,
        "ratio_to_limit_no_image": env_without_image / limit_without_image,
        "reset_ms": reset_time * 1e3,
    }


def report(figures: dict[str, Any]) -> str:
    """The benchmark table."""
    rows = [
        ["physics steps/s (scene, random motion)", figures["physics_steps_per_s"], "", ""],
        *[
            [f"render frames/s, eye-in-hand {size} x {size}", fps, "", ""]
            for size, fps in figures["render_fps"].items()
        ],
        [
            "env steps/s, 84 x 84 image",
            figures["env_steps_per_s_image"],
            figures["limit_steps_per_s_image"],
            figures["ratio_to_limit_image"],
        ],
        [
            "env steps/s, no image",
            figures["env_steps_per_s_no_image"],
            figures["limit_steps_per_s_no_image"],
            figures["ratio_to_limit_no_image"],
        ],
        ["reset (ms, IK + checks)", figures["reset_ms"], "", ""],
    ]
    title = f"{PEG_IN_HOLE_ID} speed on one core (cpu {figures['core']}, frame_skip {figures['frame_skip']})"
    return title + "\n" + format_table(["measure", "value", "limit", "ratio"], rows)
