"""The end-to-end baseline's cost: a CrossQ gradient step on pixels, and the whole loop on the real env.

Rows of the first table: ms per gradient step of CrossQ with :class:`cfpred.rl.pixels.PixelEncoder` in
front of its networks, on random pixels of each image side, at batch 128 and 256, with
:class:`~cfpred.rl.pixels.PixelCrossQ`'s unrolled loop, and once with SBX's own (``jax.lax.fori_loop``, the
convolutions inside a loop body); the psi arm's learner (a 31-D state, no encoder) for scale. The second: env steps/s of
``PolicyTrainer``'s own episodes with the Fig. 4A end-to-end arm's settings (28 x 28 pixels, the oracle
reward, batch 128, 8 gradient steps every 4 env steps), timed after the warm-up. One core, one thread.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from cfpred.tables import format_table
from cfpred.threads import use_available_cores

SIDES = (21, 28, 42)
"""Image sides: the env's 84 x 84 averaged over 4, 3 and 2 pixel blocks."""
BATCHES = (128, 256)
GRADIENT_STEPS = 8
"""Gradient steps per ``train`` call: the profile's 8 every 4 env steps."""


def _ms_per_gradient_step(side: int | None, batch: int, unrolled: bool, calls: int = 3) -> float:
    """ms per gradient step of CrossQ on random data (``side`` None: the psi arm's 31-D state, no encoder)."""
    from sbx import CrossQ
    from stable_baselines3.common.logger import configure

    from cfpred.bench.online_speed import ToyEnv
    from cfpred.rl.agents import replay_buffer
    from cfpred.rl.pixels import PixelCrossQ, pixel_policy_kwargs

    size = 31 if side is None else side * side * 3 + 7
    policy_kwargs: dict[str, Any] = {"net_arch": [64, 64], **(pixel_policy_kwargs(CrossQ, side) if side else {})}
    algorithm = PixelCrossQ if unrolled else CrossQ
    agent = algorithm("MlpPolicy", ToyEnv(size), buffer_size=4096, learning_starts=0, policy_kwargs=policy_kwargs)
    agent.set_logger(configure(None, [""]))
    rng, buffer = np.random.default_rng(0), replay_buffer(agent)
    for _ in range(2 * batch):
        observation = rng.random((1, size), dtype=np.float32)
        buffer.add(observation, observation, rng.uniform(-1, 1, (1, 7)), rng.random(1), np.zeros(1), [{}])
    for _ in range(3):  # compiles each of the three policy-delay offsets
        agent.train(gradient_steps=GRADIENT_STEPS, batch_size=batch)
    start = time.perf_counter()
    for _ in range(calls):
        agent.train(gradient_steps=GRADIENT_STEPS, batch_size=batch)
    return (time.perf_counter() - start) / (calls * GRADIENT_STEPS) * 1000


def _end_to_end_loop(steps: int, learning_starts: int = 300) -> float:
    """Env steps/s of the end-to-end arm's training loop after ``learning_starts`` and 200 compiling steps."""
    from cfpred.bench.online_speed import trainer_steps_per_second
    from cfpred.experiments.panels import PANELS
    from cfpred.rl.config import PolicyTrainConfig

    arm = PANELS["A"].arm("end_to_end")
    config = PolicyTrainConfig(
        **{**arm.overrides, "train_freq": 4, "gradient_steps": 8, "learning_starts": learning_starts},
        steps=10**9,
        eval_interval=10**9,
    )
    return trainer_steps_per_second(config, steps)


def measure(steps: int = 400) -> dict[str, Any]:
    """Times every row on the first core of this process's affinity, one after the other.

    SBX's own loop is timed at the end-to-end arm's setting only (28 x 28, batch 128): on pixels it takes
    seconds per gradient step.
    """
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    threads = use_available_cores()
    rows = [
        {"side": None, "batch": batch, "loop": "SBX", "ms": _ms_per_gradient_step(None, batch, False)}
        for batch in BATCHES
    ]
    rows += [
        {"side": side, "batch": batch, "loop": "unrolled", "ms": _ms_per_gradient_step(side, batch, True)}
        for batch in BATCHES
        for side in SIDES
    ]
    rows.append({"side": 28, "batch": 128, "loop": "SBX", "ms": _ms_per_gradient_step(28, 128, False, calls=1)})
    return {"threads": threads, "gradient_steps": rows, "steps": steps, "loop": _end_to_end_loop(steps)}


def report(figures: dict[str, Any]) -> str:
    """The two tables."""
    rows = [
        [
            "psi state (31-D, no encoder)" if row["side"] is None else f"{row['side']} x {row['side']} pixels",
            row["batch"],
            row["loop"],
            row["ms"],
        ]
        for row in figures["gradient_steps"]
    ]
    steps = format_table(["state", "batch", "loop", "ms per gradient step"], rows)
    loop = format_table(
        ["run", "timed steps", "env steps/s"],
        [
            [
                "end-to-end arm (28 x 28, SAC + shifts, oracle, batch 128, 8 per 4 steps)",
                figures["steps"],
                figures["loop"],
            ]
        ],
    )
    return (
        f"CrossQ gradient step, {figures['threads']} thread, {GRADIENT_STEPS} steps per call\n{steps}\n\n"
        f"The end-to-end arm's training loop on the real env\n{loop}"
    )
