"""``cfpred experiment grasp-study``: the simulated workcell's grasps, fed and held, measured and tabled."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from cfpred.cli import cli
from cfpred.experiments.grasp_study import grasp_study


def test_the_study_grasps_every_fed_peg_and_tables_what_the_fingers_did() -> None:
    figures = grasp_study(4, seed=0)
    assert figures["held"] == 4 and all(len(values) == 4 for values in figures["absolute"].values())
    absolute = figures["absolute"]
    # The pads square the peg up: what is left of the feed's askew rotations is a small part of them.
    assert max(absolute["yaw_deg"]) < 0.2 * max(absolute["fed_yaw_deg"])
    assert max(absolute["offset_mm"]) < 1.0 and max(absolute["tilt_deg"]) < 1.5
    assert grasp_study(4, seed=0)["absolute"] == absolute  # seeded: the same draws, the same grasps
    result = CliRunner().invoke(cli, ["experiment", "grasp-study", "--draws", "2"])
    assert result.exit_code == 0, result.output
    assert "| held offset - drawn offset (mm)" in result.output and "2 of 2 grasps held" in result.output
    with pytest.raises(ValueError, match="draws must be >= 1, got 0"):
        grasp_study(0, seed=0)
