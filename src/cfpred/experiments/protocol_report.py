"""``cfpred experiment protocol-report``: a protocol run's table, archived runs side by side, how their
training episodes ended, and Fig. 6 (the training curve with the grasp switch)."""

from __future__ import annotations

import collections
import json
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.experiments.protocol import (
    FIGURES_NAME,
    GRASP_SCHEDULE,
    OUTCOME_STEPS,
    PAPER_COLLECTION_HOURS,
    PAPER_OFFLINE_HOURS,
    PAPER_ONLINE_HOURS,
    PAPER_ROBOT_HOURS_TO_84,
    after_switch,
    grasp_switch_index,
    inserted_before_switch,
)
from cfpred.experiments.protocol_targets import FALSE_CALLS_FIGURE, FINAL_INSERTED_FIGURE, targets_table
from cfpred.experiments.scenarios import endings_text
from cfpred.files import atomic_path
from cfpred.rl.run_dir import SUCCESS_WINDOW, EpisodeRow, read_episodes
from cfpred.robot.safety import SafetyLimits
from cfpred.robot.success import recorded_label_depth
from cfpred.tables import format_table, rate_text
from cfpred.task import SUCCESS_DEPTH


def protocol_targets_report(results: Path, names: list[str] | None = None) -> str:
    """The protocol's open targets (:data:`~cfpred.experiments.protocol_targets.TARGETS`) for the archived
    runs under ``results`` (all, or those of ``names``): each run's figure, whether it meets each, on how many.

    Raises:
        FileNotFoundError: no such archived run.
    """
    runs = archived_runs(results, names)
    return targets_table(runs, [_archived_figures(run) for run in runs])


def _two_decimals(rate: float | None) -> str:
    """A rate as the table prints it; ``n/a`` for one that a protocol run from before it was measured lacks."""
    return "n/a" if rate is None else f"{rate:.2f}"


def protocol_table(figures: dict[str, Any]) -> str:
    """The protocol's figures as one Markdown table: the run, the classifiers, the Fig. 7 scenarios."""
    return format_table(["figure", "value"], protocol_rows(figures))


def archived_runs(results: Path, names: list[str] | None = None) -> list[Path]:
    """The archived protocol runs under ``results`` (each a directory with its ``protocol.json``), in name
    order, or those of ``names``, in that order.

    Raises:
        FileNotFoundError: no archived run under ``results``, or a name that is not one.
    """
    runs = sorted(path.parent for path in Path(results).glob(f"*/{FIGURES_NAME}"))
    if not runs:
        raise FileNotFoundError(f"no archived protocol run (DIR/{FIGURES_NAME}) under {results}")
    if names is None:
        return runs
    by_name = {run.name: run for run in runs}
    unknown = [name for name in names if name not in by_name]
    if unknown:
        raise FileNotFoundError(f"no archived protocol run {unknown} under {results}; there are {sorted(by_name)}")
    return [by_name[name] for name in names]


def protocol_report(results: Path, names: list[str] | None = None) -> str:
    """The archived protocol runs under ``results`` (all, or those of ``names``: :func:`archived_runs`) side
    by side, one column each, then how each run's training episodes ended.

    Raises:
        FileNotFoundError: no such archived run.
        ValueError: runs whose tables list other figures (other scenarios), which cannot share rows.
    """
    runs = archived_runs(results, names)
    columns = [protocol_rows(_archived_figures(run)) for run in runs]
    labels = [row[0] for row in columns[0]]
    for run, rows in zip(runs, columns):
        if [row[0] for row in rows] != labels:
            raise ValueError(f"{run.name} lists other figures than {runs[0].name}: compare them apart")
    table = format_table(
        ["figure", *(run.name for run in runs)],
        [[label, *(rows[i][1] for rows in columns)] for i, label in enumerate(labels)],
    )
    outcomes = [f"{run.name}:\n{training_outcomes(run / 'policy')}" for run in runs]
    reviews = [f"{run.name}:\n{text}" for run in runs if (text := doubtful_call_review(run / "policy")) is not None]
    return "\n\n".join([table, *outcomes, *reviews])


def _after_switch_rows(after: dict[str, float] | None) -> list[list[object]]:
    """The rows of the training episodes from the grasp switch on (``after``: what
    :func:`~cfpred.experiments.protocol.after_switch` returns; n/a where it returned None)."""
    return [
        [
            FALSE_CALLS_FIGURE,
            "n/a" if after is None else f"{after['false_calls_per_20k']:.1f}",
        ],
        [
            "from the switch on: insertion rate (the simulator's ground truth)",
            _two_decimals(None if after is None else after["inserted_rate"]),
        ],
    ]


def _labelling_rows(rounds: list[dict[str, Any]]) -> list[list[object]]:
    """The labelling rounds at drawn grasps (:mod:`cfpred.experiments.grasp_labels`), in rows that every run
    has (a run without rounds says none), so that runs with and without them share a table."""
    per_round = "; ".join(
        f"{r['calls']}, {r['overruled']}, {'n/a' if r['missed'] is None else r['missed']}" for r in rounds
    )
    hours = sum(r["robot_seconds"] for r in rounds) / 3600
    return [
        [
            "labelling rounds at drawn grasps (PBVS episodes each)",
            f"{len(rounds)} ({rounds[0]['episodes']})" if rounds else 0,
        ],
        ["labelling, each round: the pair's calls, overruled, insertions it missed", per_round or "-"],
        ["labelling: the operator's answers, robot hours", f"{sum(r['calls'] for r in rounds)}, {hours:.2f}"],
    ]


def timeline_rows(figures: dict[str, Any]) -> list[list[object]]:
    """The paper's timeline (Sec. V-B) from a run's figures: the offline stages' robot hours (teaching,
    collection with the pair's own runs where it has them, labelling) and compute hours (GVF, classifiers),
    the online stage's robot hours, and their sums beside the paper's; ``n/a`` for a run from before the
    protocol kept them, or whose offline stages were copied in without their ``timeline.json``."""
    timeline = figures.get("timeline", {})
    robot, compute = timeline.get("robot_hours", {}), timeline.get("compute_hours", {})
    labelling = sum(r["robot_seconds"] for r in figures.get("label_rounds", [])) / 3600
    online = figures["robot_hours"]
    labels = [
        f"timeline: offline robot hours, teaching + collection + labelling (the paper: {PAPER_COLLECTION_HOURS})",
        "timeline: offline compute hours, GVF + classifiers (this machine)",
        f"timeline: offline hours in all (the paper: {PAPER_OFFLINE_HOURS})",
        f"timeline: online robot hours (the paper: {PAPER_ONLINE_HOURS}); the simulated run's compute hours",
        f"timeline: hours in all, offline + online robot (the paper: {PAPER_OFFLINE_HOURS + PAPER_ONLINE_HOURS:g})",
    ]
    if "collection" not in robot or "gvf" not in compute:
        values = ["n/a", "n/a", "n/a", f"{online:.2f}; n/a", "n/a"]
    else:
        collection = robot["collection"] + robot.get("pair_collection", 0.0)  # the pair's own runs, if any
        offline_robot = robot.get("teach", 0.0) + collection + labelling
        offline_compute = sum(compute.values())
        parts = ", ".join(f"{stage} {hours:.2f}" for stage, hours in compute.items())
        values = [
            f"{offline_robot:.2f} ({robot.get('teach', 0.0):.2f} + {collection:.2f} + {labelling:.2f})",
            f"{offline_compute:.2f} ({parts})",
            f"{offline_robot + offline_compute:.2f}",
            f"{online:.2f}; {timeline['online_wall_hours']:.2f}",
            f"{offline_robot + offline_compute + online:.2f}",
        ]
    return [[label, value] for label, value in zip(labels, values)]


def _review_text(review: dict[str, Any] | None) -> str:
    """The online stage's review of the pair's doubtful calls (``protocol --review-below``) in words."""
    if review is None:
        return "none"
    per_hour = review["answers_per_robot_hour"]
    return (
        f"calls below {review['review_below']:g}: {review['answers']} answers ({review['overruled']} overruled), "
        f"{'n/a' if per_hour is None else f'{per_hour:.0f}'} per robot hour"
    )


def _trial_depths_text(scenarios: list[dict[str, Any]], key: str) -> str:
    """How many Fig. 7 trials a scenario row's ``key`` lists (``depths_mm_called_not_inserted``: the pair's
    false calls; ``depths_mm_inserted_not_called``: its misses), and how deep their pegs were; ``n/a`` for a
    run from before the protocol recorded them."""
    if not all(key in row for row in scenarios):
        return "n/a"
    depths = [depth for row in scenarios for depth in row[key]]
    return f"{len(depths)} ({min(depths):.1f} to {max(depths):.1f} mm)" if depths else "0"


def _archived_figures(run: Path) -> dict[str, Any]:
    """An archived run's figures; runs from before the protocol recorded its torque thresholds and success
    frames get them from their policy's config.json (thresholds None there: libfranka's example values)."""
    figures = json.loads((run / FIGURES_NAME).read_text())
    config = json.loads((run / "policy" / "config.json").read_text())["config"]
    if "torque_thresholds" not in figures:
        thresholds = config["torque_thresholds"]
        figures["torque_thresholds"] = list(SafetyLimits.with_torque_thresholds(thresholds).torque_thresholds)
    figures.setdefault("success_frames", config.get("success_frames", 1))  # 1 before it was a setting
    if "inserted_before_switch" not in figures:
        figures["inserted_before_switch"] = inserted_before_switch(run / "policy")
    if "after_switch" not in figures:
        figures["after_switch"] = after_switch(run / "policy")
    return figures


def plot_training(results: Path, destination: Path, names: list[str] | None = None) -> None:
    """Fig. 6 of the archived runs under ``results`` (all, or those of ``names``): the success rate of the
    last 100 training episodes (as the pair called it, solid; the simulator's insertions, dotted) against
    robot hours, the schedule's 84 % and each run's grasp switch marked.

    Raises:
        FileNotFoundError: no such archived run.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = archived_runs(results, names)
    figure, axes = plt.subplots(figsize=(10.5, 4.5))
    for index, run in enumerate(runs):
        episodes = read_episodes(run / "policy")
        hours = [(e.robot_seconds or 0.0) / 3600 for e in episodes]
        colour = f"C{index}"
        axes.plot(hours, [e.success_rate_100 for e in episodes], color=colour, label=run.name)
        axes.plot(hours, _last_window_rate([bool(e.inserted) for e in episodes]), color=colour, linestyle=":")
        switch = next((h for h, e in zip(hours, episodes) if e.grasp_randomized), None)
        if switch is not None:
            axes.axvline(switch, color=colour, linestyle="--", linewidth=1)
    axes.axhline(GRASP_SCHEDULE, color="grey", linewidth=0.8)
    axes.text(0, GRASP_SCHEDULE + 0.01, "the grasp changes from here (dashed: when it did)", fontsize=7)
    axes.set(
        xlabel="robot hours",
        ylabel="success rate of the last 100 episodes",
        ylim=(0, 1),
        title="the protocol's training (solid: the pair's calls; dotted: the simulator's insertions)",
    )
    axes.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1))  # beside the curves, not on them
    figure.tight_layout()
    destination.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(destination) as staged:
        figure.savefig(staged, dpi=120, format="png")
    plt.close(figure)


def _last_window_rate(outcomes: list[bool]) -> np.ndarray:
    """The rate of ``outcomes`` over the last :data:`~cfpred.rl.run_dir.SUCCESS_WINDOW` at each episode, over
    fewer before there are that many: as the trainer computes ``success_rate_100``."""
    ends = np.arange(1, len(outcomes) + 1)
    starts = np.maximum(0, ends - SUCCESS_WINDOW)
    counts = np.concatenate([[0], np.cumsum(outcomes)])
    return (counts[ends] - counts[starts]) / (ends - starts)


def training_outcomes(policy_run: Path, window: int = OUTCOME_STEPS) -> str:
    """How a protocol run's training episodes ended, per ``window`` online steps: the pair's calls of success,
    the simulator's insertions, where the two disagree, and the episodes that ended early without a call.
    Runs that log ``ended_by`` split those early ends into torque stops (with the joints that stopped most),
    workspace stops and reflexes, and count the time limits; older runs give one count of early ends.

    Raises:
        KeyError: a run without the ground truth (``inserted``: runs from before it was logged).
    """
    from cfpred.task import MAX_EPISODE_STEPS

    episodes = read_episodes(policy_run)
    if episodes and episodes[0].inserted is None:
        raise KeyError(f"{policy_run} logs no ground truth (inserted): a run from before it was logged")
    by_ending = bool(episodes) and episodes[0].ended_by is not None
    with_depth = bool(episodes) and episodes[0].insertion_depth_mm is not None
    rows = []
    for start in range(0, episodes[-1].step if episodes else 0, window):
        chunk = [e for e in episodes if start < e.step <= start + window]
        called = [e.success for e in chunk]
        inserted = [bool(e.inserted) for e in chunk]
        row: list[object] = [
            f"{start // 1000}k to {(start + window) // 1000}k",
            len(chunk),
            sum(called),
            sum(inserted),
            _false_calls(chunk, called, inserted, with_depth),
            sum(i and not c for c, i in zip(called, inserted)),
        ]
        if by_ending:
            row += _endings([e.ended_by or "" for e in chunk])
        else:
            row.append(sum(e.length < MAX_EPISODE_STEPS and not c for e, c in zip(chunk, called)))
        rows.append(row)
    headers = ["online steps", "episodes", "called success", "inserted", "called, not inserted"]
    headers.append("inserted, not called")
    if by_ending:
        headers += ["torque stop (by joint)", "workspace stop", "reflex", "time limit"]
    else:
        headers.append("ended early, not called")
    return format_table(headers, rows)


REVIEW_BELOW = (0.9, 0.99, 0.999, 0.9999)
"""Confidences of the pair (the smaller of its two probabilities) below which :func:`doubtful_call_review`
counts what a review of those calls only would have asked."""


def doubtful_call_review(policy_run: Path) -> str | None:
    """What a review of the pair's doubtful calls only would have asked of the operator from the grasp switch
    on, from the run's log: per confidence bound (:data:`REVIEW_BELOW`, and every call), the calls below it
    (per 20k steps and per robot hour) and how many of the calls without an insertion are among them. A count
    on the run as it went (an overruled call would have changed what the policy learned after it). None for
    a run that logs no confidences (a run from before ``call_confidence``) or whose grasp never switched.
    """
    logged = read_episodes(policy_run)
    switch = grasp_switch_index(logged)
    episodes = [] if switch is None else logged[switch:]
    calls = [e for e in episodes if e.call_confidence is not None]
    if not calls:
        return None
    before = logged[switch - 1] if switch else None  # the switch came where this episode ended
    steps = episodes[-1].step - (before.step if before else 0)
    hours = ((episodes[-1].robot_seconds or 0.0) - ((before.robot_seconds or 0.0) if before else 0.0)) / 3600
    wrong = [e for e in calls if not e.inserted]
    rows = []
    for bound in (*REVIEW_BELOW, None):
        asked = [e for e in calls if bound is None or (e.call_confidence or 0.0) < bound]
        caught = sum(not e.inserted for e in asked)
        rows.append(
            [
                "every call" if bound is None else f"below {bound:g}",
                f"{len(asked) * OUTCOME_STEPS / steps:.1f}",
                f"{len(asked) / hours:.0f}" if hours > 0 else "n/a",
                f"{caught} of {len(wrong)}",
                f"{(len(wrong) - caught) * OUTCOME_STEPS / steps:.1f}",
            ]
        )
    headers = ["review the calls", f"calls asked per {OUTCOME_STEPS // 1000}k steps", "labels per robot hour"]
    headers += ["calls without an insertion among them", f"left unasked per {OUTCOME_STEPS // 1000}k steps"]
    confidence = (
        f"; the pair's confidence in those: median {np.median([e.call_confidence for e in wrong]):.4f}" if wrong else ""
    )
    lead = (
        f"from the grasp switch on ({steps} steps, {len(calls)} calls, {len(wrong)} without an insertion"
        f"{confidence}; quartiles of the confidence of every call: "
        f"{', '.join(f'{q:.4f}' for q in np.quantile([e.call_confidence for e in calls], (0.25, 0.5, 0.75)))})"
    )
    return f"{lead}\n{format_table(headers, rows)}"


def _false_calls(chunk: list[EpisodeRow], called: list[bool], inserted: list[bool], with_depth: bool) -> object:
    """The episodes called successes without an insertion; with the median depth of their pegs where logged."""
    depths = [e.insertion_depth_mm or 0.0 for e, c, i in zip(chunk, called, inserted) if c and not i and with_depth]
    count = sum(c and not i for c, i in zip(called, inserted))
    return f"{count} (median {np.median(depths):.1f} mm deep)" if depths else count


def _endings(endings: list[str]) -> list[object]:
    """Counts of torque stops (and the two joints that stopped most), workspace stops, reflexes, time limits."""
    joints = collections.Counter(e.removeprefix("torque stop, joint ") for e in endings if e.startswith("torque stop"))
    most = ", ".join(f"j{joint}: {count}" for joint, count in joints.most_common(2))
    torque_stops = sum(joints.values())
    return [
        f"{torque_stops} ({most})" if torque_stops else "0",
        endings.count("workspace stop"),
        endings.count("reflex"),
        endings.count("time limit"),
    ]


def _online_steps(figures: dict[str, Any]) -> object:
    """The online stage's steps, with the steps where a run had ended before it was continued (``--steps``)."""
    continued = figures.get("continued_at")
    return f"{figures['steps']} (continued at {', '.join(map(str, continued))})" if continued else figures["steps"]


def _kept_policy_text(figures: dict[str, Any]) -> str:
    """Which of the online stage's policies the Fig. 7 trials tested, and from which step."""
    if "kept_policy" not in figures:
        return "the final one"
    return f"the best evaluated (step {figures['kept_policy_step']:,})"


def protocol_rows(figures: dict[str, Any]) -> list[list[object]]:
    """The protocol table's rows: [figure, value]."""
    hours = figures["robot_hours_to_84"]
    pair = figures["classifiers"]["pair"]
    rows: list[list[object]] = [
        [f"robot hours to 84 % (the paper: {PAPER_ROBOT_HOURS_TO_84})", "not reached" if hours is None else hours],
        ["robot hours in all", f"{figures['robot_hours']:.2f}"],
        ["online steps", _online_steps(figures)],
        ["seed of the online stage", figures.get("policy_seed", "n/a")],
        [
            "torque noise and bias on F_t (Nm)",
            f"{figures.get('torque_noise_std', 'n/a')}, {figures.get('torque_bias', 'n/a')}",
        ],
        [
            "safety monitor's torque stop thresholds (Nm)",
            ", ".join(f"{t:g}" for t in figures["torque_thresholds"]) if "torque_thresholds" in figures else "n/a",
        ],
        ["frames in a row the pair must agree on", figures.get("success_frames", 1)],
        ["radius of the training slot's random displacement (m; 0: fixed)", f"{figures.get('slot_shift', 0.0):g}"],
        [
            f"depth of the offline runs' success labels (mm; inserted from {1000 * SUCCESS_DEPTH:g} mm)",
            f"{1000 * recorded_label_depth(figures):g}",
        ],
        ["the offline runs' grasps", "drawn" if figures.get("drawn_grasps") else "taught"],
        [
            "radius of the offline runs' slot displacement (m; 0: where the target was taught)",
            f"{figures.get('offline_slot_shift', 0.0):g}",
        ],
        ["the GVF reads the joint angles", "yes" if figures.get("gvf_reads_joints", True) else "no"],
        ["the grasp changes", "by the gripper" if figures.get("gripper_grasps") else "placed"],
        [
            "the classifier pair's offline runs",
            "its own, at the taught grasp and slot" if figures.get("pair_runs") == "taught" else "the GVF's",
        ],
        ["the policy's entropy target (default: -dim(actions))", f"{figures.get('target_entropy', 'default')}"],
        [
            "a safety stop or reflex in the learning",
            f"a failure, reward -{figures['stop_penalty']:g}" if "stop_penalty" in figures else "a truncation",
        ],
        ["the operator's review of the pair's calls in training", _review_text(figures.get("review"))],
        ["step at which the grasp began to change", figures["grasp_switch_step"] or "never"],
        [
            "insertion rate over the 100 episodes before it (the simulator's ground truth)",
            _two_decimals(figures.get("inserted_before_switch")),
        ],
        *_after_switch_rows(figures.get("after_switch")),
        [
            "final success rate (last 100 episodes, as the classifier pair called it)",
            f"{figures['final_success_rate_100']:.2f}",
        ],
        [
            FINAL_INSERTED_FIGURE,
            _two_decimals(figures.get("final_inserted_rate_100")),
        ],
        ["classifier pair: held-out accuracy", rate_text(pair["accuracy"])],
        ["classifier pair: held-out false-positive rate", rate_text(pair["false_positive_rate"])],
        ["classifier pair: held-out false-negative rate", rate_text(pair["false_negative_rate"])],
    ]
    rows += _labelling_rows(figures.get("label_rounds", []))
    rows += timeline_rows(figures)
    rows.append(["the policy the Fig. 7 trials test", _kept_policy_text(figures)])
    rows += [
        [
            f"Fig. 7 {row['scenario']} ({row['trials']} trials)",
            f"{row['success_rate']:.2f} [{row['ci_low']:.2f}, {row['ci_high']:.2f}]"
            + (f", inserted {row['inserted_rate']:.2f}" if "inserted_rate" in row else ""),
        ]
        for row in figures["scenarios"]
    ]
    depth_label = f"the peg's depth; inserted from {1000 * SUCCESS_DEPTH:g} mm"
    for what, key in (
        ("calls without an insertion", "depths_mm_called_not_inserted"),
        ("insertions not called", "depths_mm_inserted_not_called"),
    ):
        rows.append([f"Fig. 7, all scenarios: {what} ({depth_label})", _trial_depths_text(figures["scenarios"], key)])
    nominal = next(row for row in figures["scenarios"] if row["scenario"] == "nominal")
    rows.append(
        ["Fig. 7 nominal: how the trials ended", endings_text(nominal["endings"]) if "endings" in nominal else "n/a"]
    )
    return rows
