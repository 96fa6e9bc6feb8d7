"""``cfpred evaluate-scenarios``: a trained policy under the paper's Fig. 7 tests, and its Fig. 8 probing.

The paper tests its real-robot policy in continuous runs of 20 trials each: with a random grasp, with the peg
moved in the hand mid-episode, and with the slot moved mid-episode, and claims robustness to a slot moved by
less than 1 cm. Here the same tests run with a finished ``train-policy`` run's deterministic policy, on
the simulator's env or on a robot run's cell: the simulated workcell, where cfpred moves the peg and the
slot, or the Franka, where the arm holds still at the perturbation step while the operator does what the
terminal asks (re-grasp the peg as drawn, move the slot by the drawn displacement; put it back after the
trial). Every scenario plays the same seeded episodes, so their rates differ only by the perturbation:

| scenario | what changes |
|----------|--------------|
| ``nominal`` | nothing: the simulator's env as the run trained on it, or a robot run's cell at the nominal grasp |
| ``random_grasp`` | the grasp drawn from the full ranges at the start of each trial |
| ``peg_moved`` | at step :data:`PERTURB_STEP`, the peg re-seated in the hand at a grasp drawn from those ranges |
| ``slot_moved`` | at step :data:`PERTURB_STEP`, the slot shifted :data:`SLOT_SHIFT` in a random horizontal direction |
| ``slot_D`` | the same with a shift of D metres (the displacement sweep) |

A perturbed step reaches the policy one step late, as a real camera's frame would. Success rates carry a
95 % Wilson interval. The Fig. 8 plot shows the joint torques and the end-effector path of the first
moved-slot episode that touches the slot before it succeeds (a probing insertion).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cfpred.episodes import Step, deterministic, run_episode
from cfpred.progress import Progress
from cfpred.rl.run_dir import KeptPolicy
from cfpred.robot.abort import AbortKey
from cfpred.seeding import stream_rng, stream_seed
from cfpred.tables import format_table
from cfpred.task import GRASP_OFFSET_RANGE, GRASP_TILT_RANGE

logger = logging.getLogger(__name__)

PERTURB_STEP = 10
"""The step (a third of a second in) at which a mid-episode perturbation happens: the peg is still in the air."""
SLOT_SHIFT = 0.01
"""m: the moved-slot scenario's displacement, the paper's robustness bound."""
SWEEP = (0.0, 0.005, 0.01, 0.015, 0.02)
"""m: the slot displacements of the sweep."""
TRIALS = 20
"""Trials per scenario, as in the paper's Fig. 7."""


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (sound at 0 and 1 successes, unlike the normal one)."""
    if trials == 0:
        return (0.0, 1.0)
    rate = successes / trials
    centre = (rate + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A test: a name, whether the grasp is drawn from the full ranges, and the mid-episode change."""

    name: str
    random_grasp: bool = False
    move_peg: bool = False
    slot_shift: float = 0.0


def scenarios(sweep: tuple[float, ...] = SWEEP) -> tuple[Scenario, ...]:
    """Fig. 7's three tests, the nominal run they compare with, and the displacement sweep."""
    return (
        Scenario("nominal"),
        Scenario("random_grasp", random_grasp=True),
        Scenario("peg_moved", random_grasp=True, move_peg=True),
        Scenario("slot_moved", slot_shift=SLOT_SHIFT),
        *(Scenario(f"slot_{shift:g}", slot_shift=shift) for shift in sweep),
    )


def _slot_shift(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """The horizontal displacement (x, y, 0) of ``scenario``'s moved slot, in a random direction."""
    angle = rng.uniform(-np.pi, np.pi)
    return scenario.slot_shift * np.array([np.cos(angle), np.sin(angle), 0.0])


class _SimulatorHands:
    """Who changes the world in a test on the simulator's env: the env itself (its grasp is its own draw)."""

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped
        self._ranges = (self.env.grasp_offset_range, self.env.grasp_tilt_range)

    def start_scenario(self, scenario: Scenario) -> None:
        """A random-grasp scenario widens the env's grasp ranges to the full ones."""
        if scenario.random_grasp:
            self.env.grasp_offset_range, self.env.grasp_tilt_range = GRASP_OFFSET_RANGE, GRASP_TILT_RANGE

    def end_scenario(self) -> None:
        """The env's grasp ranges as they were."""
        self.env.grasp_offset_range, self.env.grasp_tilt_range = self._ranges

    def start_trial(self, scenario: Scenario, rng: np.random.Generator) -> None:
        """Nothing: the env draws the grasp from its ranges at reset."""

    def perturb(self, scenario: Scenario, rng: np.random.Generator) -> None:
        """Re-seats the peg (``move_peg``, a grasp drawn from the full ranges) and moves the slot, now."""
        from cfpred.robot.workcell import random_grasp

        layout = random_grasp(self.env.layout, rng) if scenario.move_peg else self.env.layout
        if scenario.slot_shift:
            layout = dataclasses.replace(layout, slot_position=layout.slot_position + _slot_shift(scenario, rng))
        self.env.relayout(layout)

    def end_trial(self) -> None:
        """Nothing: the next reset lays the world out anew."""

    def ground_truth(self) -> tuple[bool, float] | None:
        """None: the simulator's env already reports its ground truth as the episode's success."""
        return None

    def record(self) -> dict[str, np.ndarray]:
        """The joint torques, the end-effector position and the hole's, now."""
        world = self.env.world
        return {
            "torques": world.arm.external_torques(),
            "ee": world.ee_transform()[:3, 3].copy(),
            "hole": world.data.site_xpos[world.hole_site].copy(),
        }


class _CellHands:
    """Who changes the world in a test on a robot run's cell (:class:`~cfpred.robot.cells.RobotCell`):
    cfpred on the simulated workcell, the operator on the Franka, asked with the arm held still. The slot
    and the grasp stay until the cell moves them; each trial starts at the nominal grasp or a drawn one, and
    ends with the slot back where the target was taught."""

    def __init__(self, env: Any, cell: Any) -> None:
        self.env, self.cell = env.unwrapped, cell
        self.shift = np.zeros(3)

    def start_scenario(self, scenario: Scenario) -> None:
        """Nothing: each trial sets its grasp."""

    def end_scenario(self) -> None:
        """The peg back in the taught grasp."""
        self.cell.nominal_grasp()

    def start_trial(self, scenario: Scenario, rng: np.random.Generator) -> None:
        """The trial's grasp: drawn from ``rng`` (``random_grasp``) or the taught one."""
        if scenario.random_grasp:
            self.cell.regrasp(rng)
        else:
            self.cell.nominal_grasp()

    def perturb(self, scenario: Scenario, rng: np.random.Generator) -> None:
        """Holds the arm, then re-seats the peg (``move_peg``) and moves the slot."""
        self.env.hold()
        if scenario.move_peg:
            self.cell.regrasp(rng)
        if scenario.slot_shift:
            self.shift = _slot_shift(scenario, rng)
            self.cell.move_slot(self.shift)

    def ground_truth(self) -> tuple[bool, float] | None:
        """Whether the peg is in the (moved) slot now and how deep (mm), by the simulator's ground truth on
        the simulated workcell; None on a cell that cannot tell (a real arm's success is its detector's call)."""
        if not hasattr(self.cell, "is_success"):
            return None
        return bool(self.cell.is_success()), round(1000 * self.cell.insertion_depth(), 1)

    def end_trial(self) -> None:
        """The slot back where the target was taught."""
        if self.shift.any():
            self.shift = np.zeros(3)
            self.cell.move_slot(self.shift)

    def record(self) -> dict[str, np.ndarray]:
        """The driver's joint torques and end-effector position, and the hole's entrance (the taught target,
        moved with the slot), now."""
        reading = self.cell.driver.read()
        return {
            "torques": reading.external_torques,
            "ee": reading.ee_pose[:3, 3].copy(),
            "hole": self.env.target.pose[:3, 3] + self.shift,
        }


def _hands(env: Any) -> _SimulatorHands | _CellHands:
    """The experimenter of ``env``: its cell's when it runs on one (a robot run), else the simulator's."""
    try:
        cell = env.get_wrapper_attr("workcell")
    except AttributeError:
        return _SimulatorHands(env)
    return _CellHands(env, cell)


def _play_trial(
    env: Any,
    hands: _SimulatorHands | _CellHands,
    policy: Any,
    scenario: Scenario,
    rng: np.random.Generator,
    seed: int,
    trace: bool,
) -> tuple[bool, tuple[bool, float] | None, str | None, dict[str, np.ndarray]]:
    """One seeded episode of ``scenario`` on ``env``, whose world ``hands`` change: whether it succeeded,
    whether the peg was inserted at its end and how deep (mm) by the simulator's ground truth (None where
    ``hands`` cannot tell, or need not: see :meth:`_CellHands.ground_truth`), what ended it on a robot's env
    (its ``ended_by``, ``time limit`` when that was all; None on the simulator's env), and (``trace``) its
    per-step joint torques, end-effector position and hole position."""
    records: list[dict[str, np.ndarray]] = []

    def on_step(step: Step) -> None:
        if step.index == PERTURB_STEP - 1 and (scenario.move_peg or scenario.slot_shift):
            hands.perturb(scenario, rng)
        if trace:
            records.append(hands.record())

    hands.start_trial(scenario, rng)
    try:
        episode = run_episode(env, policy, seed, on_step=on_step)
        truth = hands.ground_truth()
    finally:
        hands.end_trial()
    traces = {key: np.array([r[key] for r in records]) for key in ("torques", "ee", "hole")}
    return episode.success, truth, episode.ending, traces


class PlayedScenario(NamedTuple):
    """The trials of one scenario, in order."""

    successes: list[bool]
    """Whether each trial succeeded, as the run's env says (a robot run: its success detector's call)."""
    inserted: list[bool | None]
    """Whether the peg was inserted at each trial's end by the simulator's ground truth (None: not known)."""
    depths: list[float | None]
    """How deep the peg's tip was in the hole at each trial's end (mm), by the same ground truth."""
    endings: list[str | None]
    """What ended each trial on a robot's env (``success``, ``torque stop, joint N``, ``workspace stop``,
    ``reflex``, ``time limit``); None on the simulator's env."""
    traces: list[dict[str, np.ndarray]]
    """What :func:`_play_trial` records of each trial (empty arrays unless traced)."""


def play_scenario(
    env: Any, agent: Any, scenario: Scenario, trials: int, seed: int, trace: bool = False
) -> PlayedScenario:
    """``trials`` seeded episodes of ``scenario`` (the same episode seeds for every scenario): whether each
    succeeded, whether its peg was inserted, and (``trace``) what :func:`_play_trial` records. On the
    simulator's env a random grasp is the env's draw from the full ranges; on a robot run's cell, the
    nominal grasp or one drawn per trial; the cell is left at the nominal grasp."""
    hands = _hands(env)
    hands.start_scenario(scenario)
    rng = stream_rng(seed, f"scenario-{scenario.name}")
    policy = deterministic(agent)
    try:
        played = [
            _play_trial(env, hands, policy, scenario, rng, stream_seed(seed, "scenario-episodes", trial), trace)
            for trial in range(trials)
        ]
    finally:
        hands.end_scenario()
    successes, truths, endings, traces = zip(*played)
    inserted = [None if truth is None else truth[0] for truth in truths]
    depths = [None if truth is None else truth[1] for truth in truths]
    return PlayedScenario(list(successes), inserted, depths, list(endings), list(traces))


def evaluate_scenarios(
    run_dir: Path,
    trials: int = TRIALS,
    seed: int = 0,
    sweep: tuple[float, ...] = SWEEP,
    plot: Path | None = None,
    kept: KeptPolicy = "final",
) -> list[dict[str, Any]]:
    """Every scenario's success rate over ``trials`` episodes of the run's ``kept`` policy
    (:data:`~cfpred.rl.run_dir.KeptPolicy`), with its interval (and, on the simulated workcell, the insertion
    rate by the ground truth and how deep the peg was in the trials called successes without an insertion and in
    those inserted but not called; on a robot, how many trials each ending had: ``endings``); writes the Fig. 8
    plot to ``plot`` when given.

    Raises:
        FileNotFoundError: the run has not been trained to the end.
        ValueError: its policy does not match its summary, or the run does not keep the ``kept`` policy.
    """
    from cfpred.rl.train import load_finished_run

    config, env, agent = load_finished_run(Path(run_dir), kept)
    try:
        with AbortKey() if config.robot is not None else contextlib.nullcontext():  # Ctrl+C: the arm at rest
            return _scenario_rows(env, agent, trials, seed, sweep, plot)
    finally:
        env.close()


def _scenario_rows(
    env: Any, agent: Any, trials: int, seed: int, sweep: tuple[float, ...], plot: Path | None
) -> list[dict[str, Any]]:
    """:func:`evaluate_scenarios`'s rows, on the run's env."""
    rows = []
    progress = Progress(logger, len(scenarios(sweep)), "scenarios")
    for scenario in scenarios(sweep):
        probing = plot is not None and scenario.name == "slot_moved"
        played = play_scenario(env, agent, scenario, trials, seed, trace=probing)
        low, high = wilson_interval(sum(played.successes), trials)
        rate = float(np.mean(played.successes))
        row = {"scenario": scenario.name, "trials": trials, "success_rate": rate, "ci_low": low, "ci_high": high}
        known = [inserted for inserted in played.inserted if inserted is not None]
        if len(known) == trials:
            row["inserted_rate"] = float(np.mean(known))
            outcomes = list(zip(played.successes, played.inserted, played.depths, strict=True))
            row["depths_mm_called_not_inserted"] = sorted(
                depth for success, inserted, depth in outcomes if success and not inserted and depth is not None
            )
            row["depths_mm_inserted_not_called"] = sorted(
                depth for success, inserted, depth in outcomes if inserted and not success and depth is not None
            )
        if None not in played.endings:
            row["endings"] = dict(sorted(collections.Counter(played.endings).items()))
        rows.append(row)
        progress.step(f"{scenario.name}: success {rate:.2f} over {trials} trials")
        if probing and plot is not None:
            plot_probing(played.successes, played.traces, plot)
    return rows


def endings_text(endings: dict[str, int]) -> str:
    """Trials per ending, most first: ``"9 success; 8 torque stop, joint 2; 3 time limit"``."""
    return "; ".join(f"{count} {ending}" for ending, count in sorted(endings.items(), key=lambda item: -item[1]))


def scenario_table(rows: list[dict[str, Any]]) -> str:
    """The scenarios' rates as a Markdown table (with the ground truth's rate and the trials' endings where
    they are known)."""
    truth = all("inserted_rate" in r for r in rows)
    ends = all("endings" in r for r in rows)
    headers = ["scenario", "trials", "success rate", "95 % interval"]
    headers += [*(["inserted (ground truth)"] if truth else []), *(["ended by"] if ends else [])]
    return format_table(
        headers,
        [
            [
                r["scenario"],
                r["trials"],
                f"{r['success_rate']:.2f}",
                f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}]",
                *([f"{r['inserted_rate']:.2f}"] if truth else []),
                *([endings_text(r["endings"])] if ends else []),
            ]
            for r in rows
        ],
    )


def plot_probing(outcomes: list[bool], traces: list[dict[str, np.ndarray]], destination: Path) -> None:
    """Fig. 8: joint torques and the end-effector's path in the first successful moved-slot episode whose
    peg touched the slot (any torque over 0.5 Nm), or the first episode when none did."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    touched = [
        i
        for i, (success, trace) in enumerate(zip(outcomes, traces))
        if success and len(trace["torques"]) and np.abs(trace["torques"]).max() > 0.5
    ]
    trace = traces[touched[0] if touched else 0]
    time = np.arange(len(trace["torques"])) / 30.0
    figure, (torque_axes, path_axes) = plt.subplots(1, 2, figsize=(11, 4))
    for joint in range(7):
        torque_axes.plot(time, trace["torques"][:, joint], label=f"joint {joint + 1}")
    torque_axes.axvline(PERTURB_STEP / 30.0, color="grey", linestyle="--", label="slot moved")
    torque_axes.set(xlabel="time (s)", ylabel="external joint torque (Nm)", title="joint torques")
    torque_axes.legend(fontsize=7, ncol=2)
    relative = (trace["ee"] - trace["hole"][-1]) * 1000
    for axis, name in enumerate("xyz"):
        path_axes.plot(time, relative[:, axis], label=f"{name}")
    path_axes.axvline(PERTURB_STEP / 30.0, color="grey", linestyle="--")
    path_axes.set(xlabel="time (s)", ylabel="end-effector from the moved hole (mm)", title="end-effector path")
    path_axes.legend(fontsize=8)
    figure.suptitle("a probing insertion after the slot moved by 1 cm" + ("" if touched else " (no contact)"))
    figure.tight_layout()
    destination.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(destination, dpi=120)
    plt.close(figure)
