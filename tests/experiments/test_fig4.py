"""Fig. 4 panels: bad input refused before any run, a tiny grid on a local Ray, resuming without redoing
finished runs, and aggregation that refuses runs of a mismatched config."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cfpred.experiments.aggregate import overview_report, panel_report, success_curve
from cfpred.experiments.fig4 import PanelJob, PanelRunsFailedError, check_ray_address, recheck_run, run_panel
from cfpred.experiments.intervals import difference_of_means, mean_and_iqm
from cfpred.experiments.panels import PANELS, Arm, Claim, Panel, chosen_arms
from cfpred.rl.run_dir import EpisodeRow, input_provenance, write_logs
from tests.manifests import as_killed_mid_run


@pytest.fixture
def offline(tiny_gvf_dir: Path, tiny_dataset_dir: Path, tmp_path: Path) -> Path:
    """A pipeline-like offline directory: the tiny dataset and GVF."""
    directory = tmp_path / "offline"
    directory.mkdir()
    (directory / "gvf").symlink_to(tiny_gvf_dir)
    (directory / "dataset").symlink_to(tiny_dataset_dir)
    return directory


def test_bad_input_is_refused_before_any_run(offline: Path, tmp_path: Path) -> None:
    job = PanelJob(panel="B", out=tmp_path / "runs", results=tmp_path / "results", offline=offline, steps=100)
    with pytest.raises(ValueError, match="unknown panel 'E'; choose one of A, B, B_sac, C, D"):
        run_panel(PanelJob(**{**job.__dict__, "panel": "E"}))
    with pytest.raises(ValueError, match="no arm 'nonsense'"):
        run_panel(PanelJob(**{**job.__dict__, "arms": ("nonsense",)}))
    future = Panel("t", (PANELS["A"].arms[0], Arm("sonar", "sonar", {"state": "sonar"})), ())
    with pytest.raises(ValueError, match=r"sonar needs state 'sonar', which cfpred does not have yet; .*--arms psi$"):
        chosen_arms(future, None)
    with pytest.raises(ValueError, match="no Ray cluster answers at 127.0.0.1:9"):
        run_panel(PanelJob(**{**job.__dict__, "arms": ("oracle",), "address": "127.0.0.1:9"}))
    with pytest.raises(ValueError, match="a running one .--address. has its own CPUs"):
        run_panel(PanelJob(**{**job.__dict__, "arms": ("oracle",), "address": "127.0.0.1:9", "num_cpus": 2}))
    with pytest.raises(ValueError, match="host:port"):
        check_ray_address("nowhere")
    with pytest.raises(ValueError, match="must hold gvf/model.pt"):
        run_panel(PanelJob(**{**job.__dict__, "arms": ("oracle",), "offline": tmp_path}))
    assert not (tmp_path / "runs").exists() and not (tmp_path / "results").exists()


def _mtimes(root: Path) -> dict[str, float]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("summary.json")}


@pytest.mark.two_cores
def test_a_tiny_panel_runs_on_ray_resumes_and_never_redoes_a_finished_run(offline: Path, tmp_path: Path) -> None:
    out, results = tmp_path / "runs", tmp_path / "results"
    job = PanelJob(
        panel="D",
        out=out,
        results=results,
        seeds=(0,),
        steps=150,
        offline=offline,
        arms=("oracle_force", "oracle_no_force"),
        num_cpus=2,
    )
    report = run_panel(job)
    assert "oracle_force" in report and "oracle_no_force" in report
    assert "oracle_force beats oracle_no_force: " in report and "auxiliary_force beats" in report
    first = _mtimes(results)
    assert sorted(first) == ["panel_D/oracle_force/seed_0/summary.json", "panel_D/oracle_no_force/seed_0/summary.json"]
    saved = json.loads((results / "panel_D/oracle_no_force/seed_0/config.json").read_text())["config"]
    assert saved["include_force"] is False and saved["reward"] == "oracle" and saved["parallel"] is False
    assert not (results / "panel_D/oracle_force/seed_0/checkpoint").exists()  # small files only
    assert (results / "panel_D/panel.png").stat().st_size > 0

    # A second seed: only the two new runs train; the finished ones are left as they are.
    run_panel(PanelJob(**{**job.__dict__, "seeds": (0, 1)}))
    second = _mtimes(results)
    assert len(second) == 4 and all(second[name] == first[name] for name in first)

    # An interrupted run (checkpoint, no summary) resumes from its checkpoint to the same summary.
    run = out / "panel_D/oracle_force/seed_1"
    finished = json.loads((run / "summary.json").read_text())
    for name in ("summary.json", "policy.msgpack"):
        (run / name).unlink()
    as_killed_mid_run(run)
    (results / "panel_D/oracle_force/seed_1/summary.json").unlink()
    run_panel(PanelJob(**{**job.__dict__, "seeds": (0, 1)}))
    resumed = json.loads((run / "summary.json").read_text())
    assert {k: v for k, v in resumed.items() if k != "wall_seconds"} == {
        k: v for k, v in finished.items() if k != "wall_seconds"
    }
    assert all(_mtimes(results)[name] == first[name] for name in first)

    # Panel B's oracle on [psi, F] is D's oracle_force run: taken from there, not trained again.
    report = run_panel(PanelJob(**{**job.__dict__, "panel": "B", "arms": ("oracle",)}))
    assert not (out / "panel_B").exists() or not any((out / "panel_B").rglob("summary.json"))
    for name in ("config.json", "episodes.csv", "summary.json"):
        twin = results / "panel_B/oracle/seed_0" / name
        assert twin.read_bytes() == (results / "panel_D/oracle_force/seed_0" / name).read_bytes()
    assert "| oracle " in report

    # An archived run's first steps trained again with this code: the same episodes.
    figures = recheck_run(results / "panel_D/oracle_force/seed_0", 100, tmp_path / "recheck")
    assert figures == {"episodes": 1, "identical": True, "first_difference": None}
    with pytest.raises(ValueError, match=r"steps must be in \[1, 150\]"):
        recheck_run(results / "panel_D/oracle_force/seed_0", 151, tmp_path / "recheck2")
    with pytest.raises(ValueError, match="not a finished run's archive"):
        recheck_run(results / "panel_D", 100, tmp_path / "recheck3")

    # A run that fails in its worker (its directory holds another run's config) is reported at the end; the
    # panel's other runs train and are archived meanwhile.
    broken = out / "panel_D/oracle_no_force/seed_2"
    shutil.copytree(out / "panel_D/oracle_force/seed_0", broken)
    (broken / "summary.json").unlink()
    as_killed_mid_run(broken)
    with pytest.raises(PanelRunsFailedError, match="oracle_no_force seed 2: ValueError: .*another configuration"):
        run_panel(PanelJob(**{**job.__dict__, "seeds": (2,)}))
    assert (results / "panel_D/oracle_force/seed_2/summary.json").is_file()
    assert not (results / "panel_D/oracle_no_force/seed_2").exists()


def test_a_run_is_described_by_its_settings_and_input_contents_not_by_path_spelling(
    offline: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.run_dir import describes_run, input_provenance, run_identity

    config = PolicyTrainConfig(gvf=str(offline / "gvf"), steps=100, seed=3)
    stored = {"config": json.loads(json.dumps(dataclasses.asdict(config))), **input_provenance(config)}
    monkeypatch.chdir(offline)
    assert describes_run(stored, run_identity(PolicyTrainConfig(gvf="gvf", steps=100, seed=3)))  # another spelling
    assert not describes_run(stored, run_identity(PolicyTrainConfig(gvf="gvf", steps=100, seed=4)))
    assert not describes_run({**stored, "gvf_model_hash": "0" * 16}, run_identity(config))  # a retrained GVF
    del stored["config"]["include_force"]  # a run from before a setting existed reads it at its default
    assert describes_run(stored, run_identity(config))
    assert not describes_run(stored, run_identity(PolicyTrainConfig(gvf="gvf", steps=100, seed=3, include_force=False)))


def _fake_run(
    root: Path, arm: Arm, seed: int, successes: list[bool], steps: int = 1000, gvf_hash: str | None = None, **config
) -> None:
    """A run directory as the runner archives it, with the given episode outcomes (10 steps each), on a GVF of
    hash ``gvf_hash`` (None: a run without a GVF)."""
    run = root / arm.name / f"seed_{seed}"
    run.mkdir(parents=True)
    window, rows = [], []
    for i, success in enumerate(successes):
        window = [*window, success][-100:]
        row = {"step": 10 * (i + 1), "episode": i + 1, "success": success, "return": 0.0, "length": 10}
        rows.append({**row, "success_rate_100": np.mean(window)})
    write_logs(run, rows, [])
    full = {"steps": steps, "seed": seed, "gvf": f"/machine/{seed}", "lam": 0.3, **arm.overrides, **config}
    provenance = {} if gvf_hash is None else {"gvf_model_hash": gvf_hash}
    (run / "config.json").write_text(json.dumps({"config": full, **provenance}))
    summary = {
        "final_success_rate_100": float(np.mean(successes[-100:])),
        "steps_to_50": None,
        "steps_to_80": None,
        "policy_sha256": f"{arm.name}/{seed}/{sum(successes)}",  # the same arm, seed and outcomes: the same run
        "wall_seconds": 900.0,
    }
    (run / "summary.json").write_text(json.dumps(summary))


def test_verdicts_follow_the_interval_of_the_difference(tmp_path: Path) -> None:
    good, bad, noisy = Arm("good", "good", {"reward": "oracle"}), Arm("bad", "bad", {}), Arm("noisy", "noisy", {})
    panel = Panel(
        "test",
        (good, bad, noisy),
        (
            Claim("good", "beats", "bad"),
            Claim("bad", "beats", "good"),
            Claim("noisy", "beats", "bad"),
            Claim("bad", "matches", "bad"),
            Claim("good", "beats", "absent"),
        ),
    )
    for seed in range(3):
        _fake_run(tmp_path, good, seed, [True] * 100)
        _fake_run(tmp_path, bad, seed, [False] * 100)
        _fake_run(tmp_path, noisy, seed, [seed < 2] * 100)  # final 0.67: it learns, on 2 seeds of 3
    report = panel_report(panel, tmp_path, steps=1000, plot=tmp_path / "panel.png")
    lines = report.splitlines()
    assert any(line.startswith("good beats bad: agrees") for line in lines)
    assert any(line.startswith("bad beats good: disagrees") for line in lines)
    assert any(line.startswith("noisy beats bad: not resolved at 3 seeds") for line in lines)
    assert "means 0.99 and 0.00; P(improvement) 1.00 [1.00, 1.00]; 3 seeds)" in report  # good beats bad
    assert any(
        line.startswith("bad matches bad: not decided: neither arm learns (final rates 0.00 and 0.00") for line in lines
    )
    assert any(line.startswith("good beats absent: not tested") for line in lines)
    assert (tmp_path / "panel.png").stat().st_size > 0


def test_the_overview_reports_every_panel_and_draws_them_side_by_side(tmp_path: Path) -> None:
    good, bad = Arm("good", "good", {}), Arm("bad", "bad", {})
    panels = {
        "X": Panel("first", (good, bad), (Claim("good", "beats", "bad"),)),
        "Y": Panel("second", (good,), (Claim("good", "matches", "good"),)),
    }
    for letter in panels:
        for seed in range(2):
            _fake_run(tmp_path / f"panel_{letter}", good, seed, [True] * 100)
            _fake_run(tmp_path / f"panel_{letter}", bad, seed, [False] * 100)
    report = overview_report(panels, tmp_path, steps=1000, plot=tmp_path / "panels.png")
    assert report.startswith("Panel X: first") and "\n\nPanel Y: second" in report
    claims = report.split("Every claim\n")[1].splitlines()
    assert [line.split(" (")[0] for line in claims[:2]] == ["X: good beats bad: agrees", "Y: good matches good: agrees"]
    table = report.split("The claims\n")[1].splitlines()
    assert [cell.strip() for cell in table[2].split("|")[1:-1]] == [
        "X",
        "good beats bad",
        "0.99 vs 0.00",
        "0.99 [0.99, 0.99]",
        "1.00 [1.00, 1.00]",
        "agrees",
        "2",
    ]
    compute = report.split("Compute per panel\n")[1].splitlines()
    assert [[cell.strip() for cell in row.split("|")[1:-1]] for row in compute[2:]] == [
        ["X", "4", "4", "1.0"],
        ["Y", "2", "0", "0.0"],  # Y's runs are X's
    ]
    for figure in ("panels.png", "panel_X/panel.png", "panel_Y/panel.png"):
        assert (tmp_path / figure).stat().st_size > 0
    shutil.rmtree(tmp_path / "panel_X" / "bad" / "seed_1")  # one seed of an arm: no verdict
    claim = overview_report(panels, tmp_path, steps=1000).split("Every claim\n")[1].splitlines()[0]
    assert claim.startswith("X: good beats bad: not resolved at 1 seed (") and claim.endswith("1 seed)")
    shutil.rmtree(tmp_path / "panel_Y")  # a panel not run in this design: named and left out
    report = overview_report(panels, tmp_path, steps=1000)
    assert f"Panel Y: no runs under {tmp_path / 'panel_Y'}" in report and "Y: good matches" not in report
    (tmp_path / "panel_Y").mkdir()
    with pytest.raises(ValueError, match="holds no finished run"):
        overview_report(panels, tmp_path, steps=1000)
    with pytest.raises(ValueError, match="holds no panel_X directory of the panels X, Y"):
        overview_report(panels, tmp_path / "nowhere", steps=1000)


def test_an_arm_with_a_cut_budget_is_compared_over_the_shorter_budget(tmp_path: Path) -> None:
    """A slow starter beats a cut arm over the whole run, but not over the cut arm's budget."""
    cut, slow = Arm("cut", "cut", {}, steps=500), Arm("slow", "slow", {})
    panel = Panel("test", (cut, slow), (Claim("slow", "beats", "cut"), Claim("cut", "beats", "slow")))
    for seed in range(3):
        _fake_run(tmp_path, cut, seed, [True] * 25 + [False] * 25, steps=500)  # 10 steps per episode
        _fake_run(tmp_path, slow, seed, [False] * 50 + [True] * 50)
    report = panel_report(panel, tmp_path, steps=1000, plot=tmp_path / "panel.png")
    assert "slow beats cut: disagrees (difference in mean success over the first 500 steps" in report
    assert "cut beats slow: agrees (difference in mean success over the first 500 steps" in report
    assert [line.split("|")[3].strip() for line in report.splitlines()[3:5]] == ["500", "1,000"]
    assert cut.budget(300) == 300 and cut.budget(1000) == 500 and slow.budget(1000) == 1000
    with pytest.raises(ValueError, match="not a run of arm 'cut' at 500 steps: it has steps 1000"):
        _fake_run(tmp_path / "long", cut, 0, [True] * 100)
        panel_report(Panel("t", (cut,), ()), tmp_path / "long", steps=1000)


def test_aggregation_refuses_runs_of_a_mismatched_config(tmp_path: Path) -> None:
    arm = Arm("oracle", "oracle", {"reward": "oracle"})
    panel = Panel("test", (arm,), ())
    _fake_run(tmp_path, arm, 0, [True] * 10)
    _fake_run(tmp_path, arm, 1, [True] * 10, lam=0.5)
    with pytest.raises(ValueError, match=r"differs from the arm's other seeds in \['lam'\]"):
        panel_report(panel, tmp_path, steps=1000)
    with pytest.raises(ValueError, match="not a run of arm 'oracle' at 2000 steps"):
        panel_report(panel, tmp_path, steps=2000)
    other = tmp_path / "other"
    _fake_run(other, arm, 0, [True] * 10, reward="terminal")
    with pytest.raises(ValueError, match="the arm sets"):
        panel_report(panel, other, steps=1000)
    with pytest.raises(ValueError, match="holds no finished run"):
        panel_report(panel, tmp_path / "empty", steps=1000)


def test_curves_and_intervals() -> None:
    episodes = [EpisodeRow(10, 1, False, 0.0, 10, 0.5), EpisodeRow(30, 2, True, 0.0, 20, 1.0)]
    np.testing.assert_array_equal(success_curve(episodes, np.array([0, 10, 20, 30, 40])), [0, 0.5, 0.5, 1, 1])
    estimates = mean_and_iqm(np.array([0.2, 0.4, 0.6]), 0, "test")
    mean = estimates["mean"]
    assert mean.point == pytest.approx(0.4) and 0.2 <= mean.low < mean.point < mean.high <= 0.6
    assert estimates["iqm"].point == pytest.approx(0.4)  # 3 seeds: the IQM trims none
    eight = np.array([0.1, 0.2, 0.35, 0.4, 0.6, 0.65, 0.8, 0.9])
    assert mean_and_iqm(eight, 0, "test") == mean_and_iqm(eight, 0, "test")  # the same draws again
    assert mean_and_iqm(eight, 0, "other") != mean_and_iqm(eight, 0, "test")  # another estimate's draws
    state = np.random.get_state()[1].copy()
    difference = difference_of_means(np.array([0.5, 0.7]), np.array([0.1, 0.2, 0.3]), 0, "test")
    assert difference.point == pytest.approx(0.4) and difference.low > 0
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # NumPy's global generator left as it was


def test_seeds_are_a_count_or_a_list_and_one_seed_is_a_list_of_one() -> None:
    import click

    from cfpred.cli.experiment import seed_list

    assert seed_list("3") == (0, 1, 2) and seed_list("0,4") == (0, 4) and seed_list("2,") == (2,)
    for bad in ("x", "-1,2", "0", ","):
        with pytest.raises(click.BadParameter, match="--seeds must"):
            seed_list(bad)
    with pytest.raises(click.BadParameter, match="seed 0 alone is '0,'"):
        seed_list("0")


def test_a_running_panel_says_where_each_unfinished_run_stands(tmp_path: Path) -> None:
    from cfpred.experiments.fig4 import running_text

    arm = Arm("psi", "psi", {})
    _fake_run(tmp_path, arm, 0, [False] * 12)  # its last checkpoint logged 12 episodes of 10 steps
    (tmp_path / "psi" / "seed_1").mkdir()  # started, before its first checkpoint
    runs = {(arm.name, seed): (tmp_path / "psi" / f"seed_{seed}", 1000) for seed in range(4)}
    assert running_text(runs) == (
        "running: psi seed 0 at 120 of 1,000 steps; psi seed 1 not at its first checkpoint; "
        "waiting: psi seed 2, psi seed 3"
    )


def test_with_an_offline_stage_per_seed_each_seeds_runs_learn_on_their_own_stage(
    offline: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Seed S's arms read stage offline_S (pipeline seed S), built once for all of them; one shared stage
    otherwise. The stages' building (the profile's collection and GVF, minutes each) is recorded here."""
    from cfpred.experiments import fig4

    built: list[tuple[Path, int]] = []

    def stage(directory: Path, profile: str, seed: int) -> tuple[Path, Path]:
        built.append((directory, seed))
        directory.mkdir(parents=True)
        for name in ("gvf", "dataset"):
            (directory / name).symlink_to(offline / name)
        return directory / "gvf", directory / "dataset"

    monkeypatch.setattr(fig4, "_offline_stage", stage)
    job = PanelJob(panel="D", out=tmp_path / "runs", results=tmp_path / "results", seeds=(0, 2), steps=100)
    per_seed = dataclasses.replace(job, offline_per_seed=True)
    stages = fig4.offline_stages(per_seed)
    assert built == [(tmp_path / "runs" / "offline_0", 0), (tmp_path / "runs" / "offline_2", 2)]
    configs = fig4.run_configs(per_seed, PANELS["D"].arms[:2], stages)
    assert list(configs) == [("oracle_force", 0), ("oracle_force", 2), ("oracle_no_force", 0), ("oracle_no_force", 2)]
    for (_, seed), config in configs.items():
        assert config.gvf == str(tmp_path / "runs" / f"offline_{seed}" / "gvf") and config.seed == seed
        assert config.prior_data == str(tmp_path / "runs" / f"offline_{seed}" / "dataset")
    shared = fig4.offline_stages(dataclasses.replace(job, offline=offline))
    assert shared == {0: (offline / "gvf", offline / "dataset"), 2: (offline / "gvf", offline / "dataset")}
    assert len(built) == 2  # a given stage is read, not built


def test_panel_b_sac_is_panel_b_with_sac_in_place_of_crossq(offline: Path, tmp_path: Path) -> None:
    from cfpred.experiments import fig4

    assert [arm.name for arm in PANELS["B_sac"].arms] == [arm.name for arm in PANELS["B"].arms]
    assert PANELS["B_sac"].claims == PANELS["B"].claims
    job = PanelJob(panel="B", out=tmp_path / "runs", results=tmp_path / "results", offline=offline, steps=100)
    stages = fig4.offline_stages(job)
    crossq = fig4.run_configs(job, PANELS["B"].arms, stages)
    sac = fig4.run_configs(dataclasses.replace(job, panel="B_sac"), PANELS["B_sac"].arms, stages)
    for key, config in crossq.items():
        assert config.algo == "crossq" and sac[key].algo == "sac"
        assert dataclasses.replace(sac[key], algo="crossq") == config


def test_panel_a_runs_psi_on_the_end_to_end_arms_learner_and_budget(offline: Path, tmp_path: Path) -> None:
    """The like-for-like arm differs from the end-to-end arm in its state only, from psi in learner and budget."""
    from cfpred.experiments import fig4

    panel = PANELS["A"]
    job = PanelJob(panel="A", out=tmp_path / "runs", results=tmp_path / "results", offline=offline, steps=100_000)
    arms = tuple(panel.arm(name) for name in ("psi", "end_to_end", "psi_end_to_end_learner"))
    configs = fig4.run_configs(job, arms, fig4.offline_stages(job))
    psi, pixels, matched = (configs[(arm.name, 0)] for arm in arms)
    for field in ("algo", "batch_size", "steps", "reward"):
        assert getattr(matched, field) == getattr(pixels, field), field
    assert dataclasses.replace(matched, algo=psi.algo, batch_size=psi.batch_size, steps=psi.steps) == psi
    assert Claim("psi_end_to_end_learner", "beats", "end_to_end") in panel.claims


def test_a_job_on_a_stage_built_again_differently_is_refused_before_any_run(offline: Path, tmp_path: Path) -> None:
    """An archived run of another arm of the seed, on another GVF than the stage's: refused at the start (the
    report would refuse it only after the new runs), naming both hashes; a run without a GVF is no conflict."""
    from cfpred.experiments import fig4

    results = tmp_path / "results"
    job = PanelJob(panel="B", arms=("oracle",), out=tmp_path / "runs", results=results, offline=offline, steps=100)
    configs = fig4.run_configs(job, (PANELS["B"].arm("oracle"),), fig4.offline_stages(job))
    stage_hash = input_provenance(configs[("oracle", 0)])["gvf_model_hash"]
    _fake_run(results / "panel_B", PANELS["B"].arm("vice"), 0, [True] * 100, gvf_hash=stage_hash)
    _fake_run(results / "panel_B", PANELS["B"].arm("terminal"), 0, [True] * 100)
    _fake_run(results / "panel_B", PANELS["B"].arm("auxiliary"), 0, [True] * 100, gvf_hash="0123456789abcdef")
    with pytest.raises(
        ValueError, match=rf"auxiliary/seed_0 learned on GVF 0123456789abcdef, .*offline/gvf is GVF {stage_hash}\. "
    ) as refused:
        run_panel(job)
    assert "vice" not in str(refused.value) and "terminal" not in str(refused.value)
    assert not (tmp_path / "runs").exists()


def test_a_panel_whose_arms_of_one_seed_learned_on_different_gvfs_is_refused(tmp_path: Path) -> None:
    good, bad, blind = Arm("good", "good", {}), Arm("bad", "bad", {}), Arm("blind", "blind", {})
    panel = Panel("test", (good, bad, blind), (Claim("good", "beats", "bad"),))
    for seed in range(2):  # one stage per seed, and a run without a GVF: accepted
        _fake_run(tmp_path / "staged", good, seed, [True] * 100, gvf_hash=f"stage{seed}")
        _fake_run(tmp_path / "staged", bad, seed, [False] * 100, gvf_hash=f"stage{seed}")
        _fake_run(tmp_path / "staged", blind, seed, [False] * 100)
    assert "good beats bad: agrees" in panel_report(panel, tmp_path / "staged", steps=1000)
    shutil.copytree(tmp_path / "staged", tmp_path / "mixed")
    shutil.rmtree(tmp_path / "mixed" / "bad" / "seed_1")
    _fake_run(tmp_path / "mixed", bad, 1, [False] * 100, gvf_hash="rebuilt")
    with pytest.raises(
        ValueError, match="seed 1's arms learned on different GVFs .good on GVF stage1; bad on GVF rebuilt"
    ):
        panel_report(panel, tmp_path / "mixed", steps=1000)
