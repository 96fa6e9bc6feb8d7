"""The Franka fault suite's judgement and report (the suite itself runs on franky-sim: ``cfpred experiment
franka-faults``, its figures in results/faults)."""

from __future__ import annotations

from cfpred.experiments.franka_faults import FAULTS, _clear, report


def test_a_clear_end_is_one_error_line_and_no_traceback() -> None:
    assert _clear("abort: the arm stops ...\nError: aborted by the operator (Ctrl+C): the arm is at rest\n")
    assert not _clear("Traceback (most recent call last):\n  ...\nRuntimeError: Net Exception\n")
    assert not _clear("Aborted!\n")  # click's own line for an unhandled Ctrl+C
    assert not _clear("Error: one\nError: two\n")


def test_the_report_counts_each_kind_and_the_aborts_that_left_the_arm_at_rest() -> None:
    rows = [
        {"trial": 0, "fault": "abort", "delay_s": 30.0, "exit": 1, "ended_clearly": True, "arm_at_rest": True},
        {"trial": 1, "fault": "server killed", "delay_s": 25.0, "exit": 1, "ended_clearly": False},
        {"trial": 2, "fault": "abort", "delay_s": 22.0, "exit": 1, "ended_clearly": True, "arm_at_rest": False},
    ]
    for row in rows:
        row.update(resumed=True, message="Error: ...")
    text = report(rows)
    assert "abort: 2 of 2 ended clearly, 2 of 2 resumed, 1 of 2 left the arm at rest" in text
    assert "server killed: 0 of 1 ended clearly, 1 of 1 resumed" in text
    assert text.count("\n| ") == 3 and set(FAULTS) >= {row["fault"] for row in rows}  # a row per trial
