"""Where a GVF's error lies: the diagnosis on a real tiny dataset and model (real rollouts, small sizes)."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.experiments.psi_diagnosis import diagnose, diagnosis_table


def test_each_state_set_is_scored_with_its_share_outside_the_random_box(
    tiny_dataset_dir: Path, tiny_gvf_dir: Path
) -> None:
    report = diagnose(tiny_gvf_dir, tiny_dataset_dir, states=4, rollouts=2, horizon=3, seed=0)
    assert list(report["sets"]) == ["held-out", "training, PBVS", "training, random"]
    assert report["random_max_action"] == 0.2
    for entry in report["sets"].values():
        assert entry["states"] == 4 and 0 <= entry["outside_random_box"] <= 1
        assert len(entry["per_gamma"]) == len(entry["error_share_outside"]) == 4
        assert all(0 <= share <= 1 for share in entry["error_share_outside"])
    assert report["sets"]["training, random"]["outside_random_box"] == 0  # its actions stay in its box
    table = diagnosis_table(report)
    assert "| training, random |" in table and "R^2 gamma 0.95" in table


def test_the_command_prints_the_table_and_the_figures(tiny_dataset_dir: Path, tiny_gvf_dir: Path) -> None:
    arguments = ["experiment", "psi-diagnosis", "--model", str(tiny_gvf_dir), "--dataset", str(tiny_dataset_dir)]
    result = CliRunner().invoke(cli, [*arguments, "--states", "2", "--rollouts", "1", "--horizon", "2", "--json"])
    assert result.exit_code == 0, result.output
    assert "| held-out" in result.output
    report = json.loads(result.output.splitlines()[-1])
    assert report["sets"]["held-out"]["states"] == 2
    saved = tiny_gvf_dir.parent / "diagnosis.json"
    saved.write_text(json.dumps(report))
    again = CliRunner().invoke(cli, ["experiment", "psi-diagnosis", "--from", str(saved)])
    assert again.exit_code == 0 and again.output == diagnosis_table(report) + "\n"
    assert CliRunner().invoke(cli, ["experiment", "psi-diagnosis"]).exit_code == 2
