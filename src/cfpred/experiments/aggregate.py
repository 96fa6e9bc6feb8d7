"""A panel's finished runs as curves, a table and verdicts, with 95 % intervals over seeds from rliable.

Reads ``ROOT/ARM/seed_S/{config.json, episodes.csv, summary.json}`` (the small files that
``cfpred experiment fig4`` archives under ``results/fig4/panel_X``), so that tables and plots are rebuilt
from committed files alone. Every interval is rliable's stratified bootstrap over the seeds
(:mod:`cfpred.experiments.intervals`), drawn from a generator named after what it estimates, so a report
rebuilt from the same files prints the same numbers.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.experiments.intervals import (
    Estimate,
    difference_of_means,
    mean_and_iqm,
    mean_curve,
    probability_of_improvement,
)
from cfpred.experiments.panels import LEARNING_FLOOR, MATCH_MARGIN, MIN_VERDICT_SEEDS, Arm, Claim, Panel
from cfpred.rl.run_dir import EpisodeRow, read_episodes
from cfpred.tables import format_table

CURVE_POINTS = 101
"""Points of the success-rate curves, evenly spaced from 0 to the budget."""

_RUN_SPECIFIC = ("seed", "gvf", "prior_data", "state_model")
"""Config fields that differ between the runs of one arm (the seed) or between machines (paths)."""


@dataclasses.dataclass(frozen=True)
class ArmRuns:
    """One arm's finished runs: seeds, their budget, episodes, summaries and the hash of each run's GVF (None
    for a run without one)."""

    arm: Arm
    seeds: tuple[int, ...]
    budget: int
    episodes: tuple[list[EpisodeRow], ...]
    summaries: tuple[dict[str, Any], ...]
    gvf_hashes: tuple[str | None, ...]

    def grid(self, horizon: int | None = None) -> np.ndarray:
        """:data:`CURVE_POINTS` steps from 0 to ``horizon`` (default: the arm's budget)."""
        return np.linspace(0, self.budget if horizon is None else horizon, CURVE_POINTS)

    def curves(self, horizon: int | None = None) -> np.ndarray:
        """Each seed's last-100 success rate on :meth:`grid`, shape (seeds, :data:`CURVE_POINTS`)."""
        return np.stack([success_curve(episodes, self.grid(horizon)) for episodes in self.episodes])


def success_curve(episodes: list[EpisodeRow], grid: np.ndarray) -> np.ndarray:
    """The last-100 success rate at each step of ``grid``: the value logged at the last episode ending at or
    before it, 0 before the first."""
    steps = np.array([e.step for e in episodes])
    rates = np.array([0.0] + [e.success_rate_100 for e in episodes])
    return rates[np.searchsorted(steps, grid, side="right")]


def _shared_config(config: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in config.items() if key not in _RUN_SPECIFIC}


def load_arm(root: Path, arm: Arm, steps: int) -> ArmRuns | None:
    """The finished runs of ``arm`` under ``root/arm.name`` in a panel of ``steps`` (None if there are none).

    Raises:
        ValueError: a run of another configuration: another budget than the arm's in ``steps``, settings that are not
            the arm's, or seeds of one arm that differ in anything but the seed (among the fields both
            configs have: an older run's config lacks the fields added since).
    """
    runs = sorted((root / arm.name).glob("seed_*/summary.json"), key=lambda p: int(p.parent.name[5:]))
    if not runs:
        return None
    budget = arm.budget(steps)
    seeds, episodes, summaries, gvf_hashes, reference = [], [], [], [], None
    for summary_file in runs:
        run = summary_file.parent
        record = json.loads((run / "config.json").read_text())
        config = record["config"]
        wrong = {key: config.get(key) for key, value in arm.overrides.items() if config.get(key) != value}
        if config["steps"] != budget or wrong:
            raise ValueError(
                f"{run} is not a run of arm {arm.name!r} at {budget} steps: it has steps {config['steps']}"
                + (f" and {wrong} (the arm sets {arm.overrides})" if wrong else "")
            )
        shared = _shared_config(config)
        if reference is not None:
            # A field that one config lacks was added to PolicyTrainConfig after that run: not compared.
            differing = sorted(key for key in set(shared) & set(reference) if shared[key] != reference[key])
            if differing:
                raise ValueError(f"{run} differs from the arm's other seeds in {differing}: refusing to average them")
        reference = shared if reference is None else {**shared, **reference}
        seeds.append(int(config["seed"]))
        episodes.append(read_episodes(run))
        summaries.append(json.loads(summary_file.read_text()))
        gvf_hashes.append(record.get("gvf_model_hash"))
    return ArmRuns(arm, tuple(seeds), budget, tuple(episodes), tuple(summaries), tuple(gvf_hashes))


def _steps_to_text(summaries: tuple[dict[str, Any], ...], key: str) -> str:
    reached = [s[key] for s in summaries if s.get(key) is not None]
    if not reached:
        return f"none of {len(summaries)}"
    return f"{int(np.median(reached)):,} ({len(reached)} of {len(summaries)})"


def panel_table(runs: dict[str, ArmRuns], seed: int = 0) -> str:
    """One row per arm: seeds, the mean and the IQM of the success over the run and the mean final rate, each
    with its 95 % interval, and the median steps to 50 % and 80 % over the seeds that reached them."""
    rows = []
    for name, arm_runs in runs.items():
        over_the_run = mean_and_iqm(arm_runs.curves().mean(axis=1), seed, f"table/{name}/over the run")
        finals = np.array([s["final_success_rate_100"] for s in arm_runs.summaries])
        rows.append(
            [
                name,
                len(arm_runs.seeds),
                f"{arm_runs.budget:,}",
                over_the_run["mean"].text(),
                over_the_run["iqm"].text(),
                mean_and_iqm(finals, seed, f"table/{name}/final")["mean"].text(),
                _steps_to_text(arm_runs.summaries, "steps_to_50"),
                _steps_to_text(arm_runs.summaries, "steps_to_80"),
            ]
        )
    return format_table(
        [
            "arm",
            "seeds",
            "steps",
            "mean success over the run",
            "IQM",
            "final rate (last 100)",
            "steps to 50 %",
            "steps to 80 %",
        ],
        rows,
    )


@dataclasses.dataclass(frozen=True)
class ClaimTest:
    """A claim tested on a panel's runs: the two arms' mean success over the shorter budget, the difference
    and the probability of improvement with their intervals, their final rates, and the verdict they give."""

    claim: Claim
    horizon: int
    cut: bool
    means: tuple[float, float]
    difference: Estimate
    improvement: Estimate
    seeds: int
    finals: tuple[float, float]
    """The two arms' final success rates (last 100 episodes), each the mean over its seeds."""

    @property
    def verdict(self) -> str:
        """``not decided`` where neither arm reaches :data:`LEARNING_FLOOR`; ``agrees`` or ``disagrees`` where
        the difference's interval clears :attr:`bar`, with at least :data:`MIN_VERDICT_SEEDS` seeds per arm;
        else ``not resolved at N seeds``."""
        if not self.learns:
            return "not decided: neither arm learns"
        if self.seeds >= MIN_VERDICT_SEEDS and self.difference.low > self.bar:
            return "agrees"
        if self.seeds >= MIN_VERDICT_SEEDS and self.difference.high < self.bar:
            return "disagrees"
        return f"not resolved at {self.seeds} seed{'s' if self.seeds != 1 else ''}"

    @property
    def learns(self) -> bool:
        """Whether one arm at least ends at :data:`LEARNING_FLOOR` or above."""
        return max(self.finals) >= LEARNING_FLOOR

    @property
    def bar(self) -> float:
        """The threshold the difference's interval must clear: 0 for ``beats``, -MATCH_MARGIN for ``matches``."""
        return 0.0 if self.claim.relation == "beats" else -MATCH_MARGIN

    def line(self) -> str:
        """``"psi beats classifier: agrees (difference in mean success 0.68 [0.66, 0.70] ...)"``."""
        claim = self.claim
        over = f" over the first {self.horizon:,} steps" if self.cut else ""
        finals = "" if self.learns else f"final rates {self.finals[0]:.2f} and {self.finals[1]:.2f}; "
        return (
            f"{claim.method} {claim.relation} {claim.baseline}: {self.verdict} "
            f"({finals}difference in mean success{over} "
            f"{self.difference.text()}, threshold {self.bar:+.1f}; means {self.means[0]:.2f} and {self.means[1]:.2f}; "
            f"P(improvement) {self.improvement.text()}; {self.seeds} seed{'s' if self.seeds != 1 else ''})"
        )


def judge_claim(claim: Claim, runs: dict[str, ArmRuns], seed: int = 0) -> ClaimTest | None:
    """The claim on ``runs`` (None when one of its arms has not run).

    ``beats`` agrees when the 95 % interval of the difference in mean success over the run lies above 0
    and disagrees when it lies below; ``matches`` agrees when it lies above -MATCH_MARGIN and disagrees when
    it lies below. Otherwise the claim is "not resolved at N seeds" (N the fewer of the two arms' seeds), as
    it is whatever its interval with an arm of fewer than :data:`MIN_VERDICT_SEEDS` seeds; where neither arm
    ends at :data:`LEARNING_FLOOR` or above it is not decided. Two arms of different budgets are compared over
    the shorter one.
    """
    if claim.method not in runs or claim.baseline not in runs:
        return None
    method, baseline = runs[claim.method], runs[claim.baseline]
    horizon = min(method.budget, baseline.budget)
    scores = (method.curves(horizon).mean(axis=1), baseline.curves(horizon).mean(axis=1))
    name = f"claim/{claim.method} {claim.relation} {claim.baseline}"
    return ClaimTest(
        claim=claim,
        horizon=horizon,
        cut=method.budget != baseline.budget,
        means=(float(scores[0].mean()), float(scores[1].mean())),
        difference=difference_of_means(*scores, seed, f"{name}/difference"),
        improvement=probability_of_improvement(*scores, seed, f"{name}/improvement"),
        seeds=min(len(method.seeds), len(baseline.seeds)),
        finals=(_mean_final(method), _mean_final(baseline)),
    )


def _mean_final(arm_runs: ArmRuns) -> float:
    """An arm's final success rate (last 100 episodes), the mean over its seeds."""
    return float(np.mean([summary["final_success_rate_100"] for summary in arm_runs.summaries]))


def verdicts(panel: Panel, runs: dict[str, ArmRuns], seed: int = 0) -> list[str]:
    """One line per claim of ``panel`` (:func:`judge_claim`); a claim one of whose arms has not run says so."""
    lines = []
    for claim in panel.claims:
        tested = judge_claim(claim, runs, seed)
        if tested is None:
            absent = [name for name in (claim.method, claim.baseline) if name not in runs]
            lines.append(f"{claim.method} {claim.relation} {claim.baseline}: not tested ({', '.join(absent)} not run)")
        else:
            lines.append(tested.line())
    return lines


def _draw_panel(axis: Any, panel: Panel, runs: dict[str, ArmRuns], steps: int, seed: int) -> None:
    """Draws ``panel`` on ``axis``: each arm's mean last-100 success rate over seeds, with its 95 % band."""
    for name, arm_runs in runs.items():
        mean, low, high = mean_curve(arm_runs.curves(), seed, f"plot/{panel.title}/{name}")
        grid, label = arm_runs.grid(), f"{arm_runs.arm.label} ({len(arm_runs.seeds)})"
        (line,) = axis.plot(grid, mean, label=label)
        axis.fill_between(grid, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
    axis.set_xlim(0, steps)
    axis.set_xlabel("online samples")
    axis.set_ylabel("success rate (last 100)")
    axis.set_ylim(-0.02, 1.02)
    axis.grid(alpha=0.3)
    axis.legend(loc="upper left", fontsize=7)
    axis.set_title(panel.title, fontsize=10)


def plot_panels(
    panels: list[tuple[Panel, dict[str, ArmRuns]]], steps: int, destination: Path, columns: int = 2, seed: int = 0
) -> None:
    """The panels as in the paper, side by side in rows of ``columns`` (one panel: one plot): the last-100
    success rate against online steps, the mean over seeds with its 95 % interval as a band, one colour per
    arm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(columns, len(panels))
    rows = -(-len(panels) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(6 * columns, 3.8 * rows), dpi=100, squeeze=False)
    for axis, (panel, runs) in zip(axes.flat, panels):
        _draw_panel(axis, panel, runs, steps, seed)
    for axis in axes.flat[len(panels) :]:
        axis.set_visible(False)
    figure.tight_layout()
    figure.savefig(destination)
    plt.close(figure)


def load_panel(panel: Panel, root: Path, steps: int) -> dict[str, ArmRuns]:
    """The finished runs under ``root`` of each of ``panel``'s arms that has any, by arm name.

    Raises:
        ValueError: no finished run at all, a run of a mismatched config (:func:`load_arm`), or arms of one seed
            that learned on different GVFs (:func:`check_one_stage_per_seed`).
    """
    runs = {arm.name: loaded for arm in panel.arms if (loaded := load_arm(Path(root), arm, steps)) is not None}
    if not runs:
        raise ValueError(f"{root} holds no finished run of this panel's arms ({', '.join(a.name for a in panel.arms)})")
    check_one_stage_per_seed(runs, root)
    return runs


def check_one_stage_per_seed(runs: dict[str, ArmRuns], root: Path) -> None:
    """Refuses a panel whose arms of one seed learned on different GVFs: a seed's arms share its offline stage
    (one stage for every seed, or stage S for seed S), so that a difference between arms is the arms'.

    Raises:
        ValueError: naming the seed and which arms used which GVF hash.
    """
    by_seed: dict[int, dict[str, list[str]]] = {}
    for name, arm_runs in runs.items():
        for seed, digest in zip(arm_runs.seeds, arm_runs.gvf_hashes, strict=True):
            if digest is not None:
                by_seed.setdefault(seed, {}).setdefault(digest, []).append(name)
    for seed, digests in sorted(by_seed.items()):
        if len(digests) > 1:
            uses = "; ".join(f"{', '.join(names)} on GVF {digest}" for digest, names in digests.items())
            raise ValueError(
                f"{root}: seed {seed}'s arms learned on different GVFs ({uses}); a seed's arms must share its "
                "offline stage: rerun the odd ones on it"
            )


def panel_report(panel: Panel, root: Path, steps: int, plot: Path | None = None) -> str:
    """The table and the verdicts of the runs under ``root`` (and the plot into ``plot``).

    Raises:
        ValueError: as :func:`load_panel`.
    """
    runs = load_panel(panel, root, steps)
    if plot is not None:
        plot_panels([(panel, runs)], steps, plot)
    return "\n".join([panel.title, panel_table(runs), *verdicts(panel, runs)])


def claims_table(loaded: dict[str, tuple[Panel, dict[str, ArmRuns]]], seed: int = 0) -> str:
    """One row per claim of every panel (the README's table): the two arms' mean success over the run, the
    difference with its interval, the probability of improvement, the verdict and the seeds it rests on."""
    rows = []
    for letter, (panel, runs) in loaded.items():
        for claim in panel.claims:
            tested = judge_claim(claim, runs, seed)
            statement = f"{claim.method} {claim.relation} {claim.baseline}"
            if tested is None:
                rows.append([letter, statement, "-", "-", "-", "not tested", 0])
                continue
            over = f" (first {tested.horizon // 1000}k)" if tested.cut else ""
            rows.append(
                [
                    letter,
                    statement + over,
                    f"{tested.means[0]:.2f} vs {tested.means[1]:.2f}",
                    tested.difference.text(),
                    tested.improvement.text(),
                    tested.verdict,
                    tested.seeds,
                ]
            )
    return format_table(["panel", "claim", "mean success", "difference", "P(improvement)", "verdict", "seeds"], rows)


def compute_table(loaded: dict[str, tuple[Panel, dict[str, ArmRuns]]]) -> str:
    """One row per panel: its finished runs, those first met in it (a run archived by an earlier panel, the
    same policy by ``policy_sha256``, is counted there: D's runs with force are B's) and their compute in
    core-hours, the sum of their ``wall_seconds`` (each run trains on one core)."""
    seen: set[str] = set()
    rows = []
    for letter, (_, runs) in loaded.items():
        summaries = [summary for arm_runs in runs.values() for summary in arm_runs.summaries]
        new = [summary for summary in summaries if summary["policy_sha256"] not in seen]
        seen.update(summary["policy_sha256"] for summary in summaries)
        hours = sum(summary["wall_seconds"] for summary in new) / 3600
        rows.append([letter, len(summaries), len(new), f"{hours:.1f}"])
    return format_table(["panel", "runs", "runs first met here", "core-hours of those"], rows)


def overview_report(panels: dict[str, Panel], root: Path, steps: int, plot: Path | None = None) -> str:
    """Every panel's report from ``root/panel_X`` (and each one's plot there), then every claim's verdict by
    panel, the claims' table (:func:`claims_table`) and the compute per panel (:func:`compute_table`);
    ``plot``: all the panels side by side in one figure.
    A panel without a directory under ``root`` (not run in this design, e.g. ``B_sac`` beside the first
    panels) is named in one line and left out.

    Raises:
        ValueError: no panel has a directory, a panel's directory has no finished run, or a run of a mismatched
            config (:func:`load_arm`).
    """
    present = {letter: panel for letter, panel in panels.items() if (root / f"panel_{letter}").is_dir()}
    if not present:
        raise ValueError(f"{root} holds no panel_X directory of the panels {', '.join(panels)}")
    loaded = {letter: (panel, load_panel(panel, root / f"panel_{letter}", steps)) for letter, panel in present.items()}
    absent = [f"Panel {letter}: no runs under {root / f'panel_{letter}'}" for letter in panels if letter not in present]
    if plot is not None:
        plot_panels(list(loaded.values()), steps, plot)
    reports: list[str] = []
    claims: list[str] = []
    for letter, (panel, runs) in loaded.items():
        plot_panels([(panel, runs)], steps, root / f"panel_{letter}" / "panel.png")
        lines = verdicts(panel, runs)
        reports.append("\n".join([f"Panel {letter}: {panel.title}", panel_table(runs), *lines]))
        claims.extend(f"{letter}: {line}" for line in lines)
    return "\n\n".join(
        [
            *reports,
            *absent,
            "\n".join(["Every claim", *claims]),
            "The claims\n" + claims_table(loaded),
            "Compute per panel\n" + compute_table(loaded),
        ]
    )


def plot_sweep(root: Path, destination: Path) -> None:
    """Draws each config of a sweep (``ROOT/CONFIG/seed_S``) as one panel arm: its seeds' mean success curve
    with its 95 % band.

    Raises:
        FileNotFoundError: ``root`` holds no finished run (``CONFIG/seed_S/summary.json``).
    """
    summaries = sorted(root.glob("*/seed_*/summary.json"))
    if not summaries:
        raise FileNotFoundError(f"{root} holds no finished run (CONFIG/seed_S/summary.json)")
    steps = json.loads(summaries[0].read_text())["steps"]
    arms = tuple(Arm(d.name, d.name, {}) for d in sorted(root.iterdir()) if d.is_dir())
    runs = {arm.name: loaded for arm in arms if (loaded := load_arm(root, arm, steps)) is not None}
    plot_panels([(Panel(f"success rate of the last 100 episodes: {root.name}", arms, ()), runs)], steps, destination)
