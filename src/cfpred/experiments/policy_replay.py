"""Where does a trained policy end its episodes, and does psi know where it is there?

Replays a ``cfpred train-policy`` run's final policy deterministically on fresh seeded episodes and reports,
per episode, how it ended: success and length, the peg's depth below the hole entrance and its distance
from the hole axis over the last ``tail`` steps, whether the peg touched the slot, the auxiliary reward
alpha, and the error of psi's gamma = 0 position against the true relative pose at the last step, for the
run's own GVF and any others given (on the very same states). A policy that "hovers" where alpha is high
but psi is wrong is exploiting the GVF's errors off the offline data; one that jams near the axis is
limited by contact, not perception.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cfpred.episodes import Episode, deterministic, run_episode
from cfpred.progress import Progress
from cfpred.seeding import stream_seed
from cfpred.tables import format_table

logger = logging.getLogger(__name__)

if TYPE_CHECKING:
    import gymnasium as gym

    from cfpred.rl.agents import Agent

REPLAY_EPISODES = "replay-episodes"
"""The random stream (:mod:`cfpred.seeding`) of the replay's episode resets: apart from training's and evaluation's."""


def _replay_episode(env: gym.Env, policy: Agent, seed: int) -> tuple[Episode, list[dict[str, Any]]]:
    """One deterministic episode of ``policy`` and the info of each of its steps."""
    infos: list[dict[str, Any]] = []
    played = run_episode(env, deterministic(policy), seed, on_step=lambda step: infos.append(step.info))
    return played, infos


def replay_policy(
    run_dir: Path, episodes: int = 30, seed: int = 0, tail: int = 20, other_gvfs: tuple[Path, ...] = ()
) -> list[dict[str, Any]]:
    """One row per replayed episode (distances in metres); ``psi_error`` maps each GVF directory to its error,
    ``alpha`` is NaN for a run without the auxiliary reward.

    Raises:
        ValueError: the run has no GVF (its state and reward read no psi).
    """
    from cfpred.gvf import load
    from cfpred.rl.train import load_finished_run

    config, env, policy = load_finished_run(run_dir)
    if config.gvf is None:
        raise ValueError(f"{run_dir} ran without a GVF (state {config.state!r}, reward {config.reward!r}): no psi")
    models = {config.gvf: load(config.gvf), **{str(path): load(path) for path in other_gvfs}}
    rows = []
    progress = Progress(logger, episodes, "episodes")
    for episode in range(episodes):
        played, infos = _replay_episode(env, policy, stream_seed(seed, REPLAY_EPISODES, episode))
        progress.step(f"episode {episode}: {'success' if played.success else 'failure'}")
        depth = [info["insertion_depth"] for info in infos]
        lateral = [info["lateral_error"] for info in infos]
        contact = [info["peg_contact"] for info in infos]
        info, raw = played.info, env.get_wrapper_attr("last_observation")
        rows.append(
            {
                "episode": episode,
                "success": played.success,
                "steps": played.steps,
                "depth": float(np.mean(depth[-tail:])),
                "lateral": float(np.mean(lateral[-tail:])),
                "peg_contact": float(np.mean(contact[-tail:])),
                "alpha": float(info.get("reward_alpha", np.nan)),
                "psi_error": {
                    name: float(np.linalg.norm(model.predict(raw)[:3] - info["relative_pose"][:3]))
                    for name, model in models.items()
                },
            }
        )
    env.close()
    return rows


def report(rows: list[dict[str, Any]]) -> str:
    """Per-episode table (mm) and a summary line per GVF."""
    names = list(rows[0]["psi_error"]) if rows else []
    table = format_table(
        [
            "episode",
            "success",
            "steps",
            "depth (mm)",
            "off axis (mm)",
            "peg contact",
            "alpha",
            *[f"psi error (mm), {name}" for name in names],
        ],
        [
            [
                r["episode"],
                r["success"],
                r["steps"],
                1000 * r["depth"],
                1000 * r["lateral"],
                r["peg_contact"],
                r["alpha"],
                *[1000 * r["psi_error"][name] for name in names],
            ]
            for r in rows
        ],
    )
    lines = [table, f"successes: {sum(r['success'] for r in rows)} of {len(rows)}"]
    failures = [r for r in rows if not r["success"]]
    if failures:
        depth, lateral = (1000 * np.median([r[key] for r in failures]) for key in ("depth", "lateral"))
        lines.append(
            f"failures over their last steps: median depth {depth:.3g} mm (negative: above the entrance), "
            f"median {lateral:.3g} mm off the axis, peg touching the slot "
            f"{np.mean([r['peg_contact'] for r in failures]):.2f} of the time"
        )
    for name in names:
        errors = [1000 * r["psi_error"][name] for r in failures]
        if errors:
            lines.append(
                f"{name}: psi gamma-0 position error at the failures' last step, median "
                f"{np.median(errors):.3g} mm, 90th percentile {np.percentile(errors, 90):.3g} mm"
            )
    return "\n".join(lines)
