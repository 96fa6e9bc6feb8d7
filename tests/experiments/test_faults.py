"""The fault-injection suite, small: kills resume to the uninterrupted result and no damage goes unseen."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.experiments.faults import report, run_faults


def test_killed_jobs_resume_identically_and_no_damage_is_silently_accepted(tmp_path: Path) -> None:
    figures = run_faults(tmp_path / "work", kills=2, damages=6, seed=0, jobs=("collect", "train-gvf"))
    for row in figures["kills"]:
        assert row["trials"] == row["resumed"] == row["identical"] == 2, row
    kinds = ["dataset", "GVF model", "policy run", "pipeline", "GVF checkpoint (resumed)"]
    assert [row["kind"] for row in figures["damage"]] == kinds
    for row in figures["damage"]:
        assert row["trials"] == 6 and row["silently accepted"] == 0, row
        assert row["detected"] + row["harmless"] == 6
    assert [row["kind"] for row in figures["edits"]] == kinds[:4]
    for row in figures["edits"]:
        assert row["trials"] >= 4 and row["detected"] == row["trials"], row  # every edit changes what is read
    table = report(figures)
    assert "| collect   |" in table and "hand edits" in table
    saved = tmp_path / "figures.json"
    saved.write_text(table.splitlines()[-1])
    printed = CliRunner().invoke(cli, ["experiment", "faults", "--from", str(saved)])
    assert printed.exit_code == 0 and printed.output == table + "\n"


def test_an_unknown_job_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown jobs"):
        run_faults(tmp_path, jobs=("teleop",))
