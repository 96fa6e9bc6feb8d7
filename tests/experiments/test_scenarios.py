"""``cfpred evaluate-scenarios``: the Fig. 7 perturbations happen as documented, on a real (tiny) run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.experiments.scenarios import PERTURB_STEP, SLOT_SHIFT, Scenario, play_scenario, wilson_interval
from cfpred.rl.train import load_finished_run, train_policy
from tests.configs import small_run


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A finished 200-step run on the true pose (no GVF needed)."""
    out = tmp_path_factory.mktemp("run") / "true_pose"
    config = small_run(state="true_pose", reward="oracle")
    train_policy(config, out, progress=False)
    return out


def test_the_wilson_interval_matches_its_formula() -> None:
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)
    low, high = wilson_interval(10, 20)
    assert (low, high) == pytest.approx((0.2993, 0.7007), abs=1e-4)


def test_a_moved_slot_moves_by_the_shift_at_the_perturbation_step(tiny_run: Path) -> None:
    _, env, agent = load_finished_run(tiny_run)
    played = play_scenario(env, agent, Scenario("slot_moved", slot_shift=SLOT_SHIFT), 2, seed=0, trace=True)
    assert played.inserted == [None, None]  # the simulator's env: its success is the ground truth
    assert played.endings == [None, None] and played.depths == [None, None]  # and it has no safety monitor
    for trace in played.traces:
        hole = trace["hole"]
        moves = np.linalg.norm(np.diff(hole, axis=0), axis=1)
        assert moves[PERTURB_STEP - 2] == pytest.approx(SLOT_SHIFT, abs=1e-9)  # between steps 9 and 10
        assert np.sum(moves > 1e-9) == 1 and abs(hole[-1, 2] - hole[0, 2]) < 1e-12
    nominal = play_scenario(env, agent, Scenario("nominal"), 2, seed=0).successes
    unshifted = play_scenario(env, agent, Scenario("slot_0", slot_shift=0.0), 2, seed=0).successes
    assert nominal == unshifted  # the same seeded episodes


def test_a_moved_peg_changes_the_grasp_and_the_ranges_are_restored(tiny_run: Path) -> None:
    _, env, agent = load_finished_run(tiny_run)
    base = env.unwrapped
    ranges = (base.grasp_offset_range, base.grasp_tilt_range)
    seen = []
    original = base.relayout

    def spy(layout):
        seen.append((base.layout.grasp_offset, layout.grasp_offset))
        original(layout)

    base.relayout = spy
    play_scenario(env, agent, Scenario("peg_moved", random_grasp=True, move_peg=True), 2, seed=0)
    assert len(seen) == 2 and all(before != after for before, after in seen)
    assert (base.grasp_offset_range, base.grasp_tilt_range) == ranges


def test_the_command_prints_every_scenario_and_draws_fig8(tiny_run: Path, tmp_path: Path) -> None:
    plot = tmp_path / "fig8.png"
    result = CliRunner().invoke(
        cli, ["evaluate-scenarios", "--run", str(tiny_run), "--trials", "1", "--sweep", "0,0.02", "--plot", str(plot)]
    )
    assert result.exit_code == 0, result.output
    for name in ("nominal", "random_grasp", "peg_moved", "slot_moved", "slot_0.02"):
        assert f"| {name}" in result.output
    assert plot.stat().st_size > 10_000
    bad = CliRunner().invoke(cli, ["evaluate-scenarios", "--run", str(tiny_run), "--sweep", "0.5"])
    assert bad.exit_code == 2 and "[0, 0.05]" in bad.output
    best = ["evaluate-scenarios", "--run", str(tiny_run), "--trials", "1", "--sweep", "0", "--kept-policy"]
    result = CliRunner().invoke(cli, [*best, "best-evaluated"])
    assert result.exit_code == 0 and "| slot_0" in result.output, result.output
    unknown = CliRunner().invoke(cli, [*best, "latest"])
    assert unknown.exit_code == 2 and "'final', 'best-evaluated'" in unknown.output
