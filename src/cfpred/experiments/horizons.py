"""Which horizons a trained psi policy uses: its deterministic success with one discount's predictions held
at their mean in its state, episode for episode against the unperturbed policy.

The training-time ablation (``cfpred experiment learning --psi-gammas``) says which predictions the
learning needs; this one says which the finished policy reads. Per run: first the unperturbed policy plays
``episodes`` seeded episodes, and the mean of each psi feature over the states it met is taken; then, for
each of the GVF's discounts, the same episodes (the same seeds) with that discount's six features replaced
by those means at every step, so that they carry no information about the state. A drop in success is what
the policy lost with that horizon. ``cfpred experiment horizon-probe RUN ...`` prints the table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cfpred.episodes import Step, deterministic, run_episode
from cfpred.experiments.scenarios import wilson_interval
from cfpred.seeding import stream_seed
from cfpred.tables import format_table

EPISODES = 50
"""Episodes per condition by default."""


def probe_horizons(run_dir: Path, episodes: int = EPISODES, seed: int = 0) -> dict[str, Any]:
    """The run's success with nothing held, then with each discount's predictions held at their mean.

    Returns:
        ``{"run": ..., "episodes": N, "rows": [{"held": None | gamma, "successes": [bool] * N}, ...]}``.

    Raises:
        FileNotFoundError: the run has not been trained to the end.
        ValueError: its state is not psi, or its policy does not match its summary.
    """
    from cfpred.rl.train import load_finished_run

    config, env, agent = load_finished_run(Path(run_dir))
    try:
        if config.state != "psi":
            raise ValueError(f"{run_dir} learned on state {config.state!r}: the horizon probe reads a psi policy's")
        gammas = env.get_wrapper_attr("state_provider").gammas
        policy = deterministic(agent)
        seeds = [stream_seed(seed, "horizon-probe", episode) for episode in range(episodes)]
        seen: list[np.ndarray] = []

        def remember(step: Step) -> None:
            seen.append(step.observation)

        baseline = [run_episode(env, policy, s, on_step=remember).success for s in seeds]
        mean = np.mean(seen, axis=0).astype(np.float32)
        rows: list[dict[str, Any]] = [{"held": None, "successes": baseline}]
        for gamma in np.unique(gammas):
            features = np.flatnonzero(np.isclose(gammas, gamma))

            def held(observation: np.ndarray, info: Any, features: np.ndarray = features) -> np.ndarray:
                observation = np.array(observation, copy=True)
                observation[features] = mean[features]
                return policy(observation, info)

            rows.append({"held": float(gamma), "successes": [run_episode(env, held, s).success for s in seeds]})
    finally:
        env.close()
    return {"run": str(run_dir), "episodes": episodes, "seed": seed, "rows": rows}


def report(probes: list[dict[str, Any]]) -> str:
    """One row per run and condition: success rate, its interval, and the episodes the unperturbed policy
    won and the held one lost; then the conditions' mean rates over the runs."""
    rows = []
    for probe in probes:
        baseline = np.array(probe["rows"][0]["successes"])
        for row in probe["rows"]:
            successes = np.array(row["successes"])
            low, high = wilson_interval(int(successes.sum()), len(successes))
            rows.append(
                [
                    Path(probe["run"]).name if len(probes) == 1 else probe["run"],
                    _condition(row["held"]),
                    f"{successes.mean():.2f}",
                    f"[{low:.2f}, {high:.2f}]",
                    int((baseline & ~successes).sum()),
                ]
            )
    table = format_table(
        ["run", "held at its mean", "success rate", "95 % interval", "episodes lost against nothing held"], rows
    )
    means = []
    for held in [row["held"] for row in probes[0]["rows"]]:
        rates = [np.mean(row["successes"]) for probe in probes for row in probe["rows"] if row["held"] == held]
        means.append(f"{_condition(held)} {np.mean(rates):.2f}")
    return f"{table}\nmean success over {len(probes)} runs: " + ", ".join(means)


def _condition(held: float | None) -> str:
    return "nothing" if held is None else f"gamma {held:g}"
