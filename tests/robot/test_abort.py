"""Ctrl+C on a robot job: the first press stops the arm at the next step and ends the job with RunAborted
(the run then resumes as if never stopped), the second ends it at once; SIGINT's handler is put back."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest

from cfpred.rl import train as train_module
from cfpred.rl.train import train_policy
from cfpred.robot.abort import ABORT_MESSAGE, AT_REST, AbortKey, RunAborted, check_abort
from cfpred.robot.simulated import SimulatedPanda
from cfpred.robot.workcell import SimulatedWorkcell
from tests.robot.test_robot_training import _config, robot_inputs  # noqa: F401 (the module's fixture)


def test_the_first_ctrl_c_asks_the_second_interrupts_and_the_handler_is_put_back(capsys) -> None:
    before = signal.getsignal(signal.SIGINT)
    workcell = SimulatedWorkcell(seed=0)
    driver = workcell.driver
    try:
        with AbortKey() as key:
            check_abort(driver)  # nothing asked yet: returns
            driver.command_joint_velocities(np.full(7, 0.2))
            assert np.abs(driver.read().joint_velocities).max() > 5 * AT_REST
            signal.raise_signal(signal.SIGINT)
            assert key.requested and ABORT_MESSAGE in capsys.readouterr().err
            with pytest.raises(RunAborted, match=r"aborted by the operator \(Ctrl\+C\): the arm is at rest"):
                check_abort(driver)
            assert np.abs(driver.read().joint_velocities).max() < AT_REST
            with pytest.raises(KeyboardInterrupt):
                signal.raise_signal(signal.SIGINT)
    finally:
        workcell.close()
    assert signal.getsignal(signal.SIGINT) is before
    check_abort(driver)  # outside every key a request no longer counts


def test_an_aborted_robot_run_stops_the_arm_and_resumes_to_the_uninterrupted_run(
    robot_inputs: tuple[Path, Path],  # noqa: F811
    tiny_gvf_dir: Path,
    tmp_path: Path,
    monkeypatch,
) -> None:
    config = _config(tiny_gvf_dir, *robot_inputs)
    whole = train_policy(config, tmp_path / "whole", progress=False)
    stops: list[float] = []
    original_update, original_stop = train_module.PolicyTrainer._update, SimulatedPanda.stop

    def update_pressing_ctrl_c(self):
        if self.steps == 230:
            signal.raise_signal(signal.SIGINT)  # the operator's key, as the terminal sends it
        original_update(self)

    def stop_and_record(self):
        reading = original_stop(self)
        stops.append(float(np.abs(reading.joint_velocities).max()))
        return reading

    with monkeypatch.context() as patch:
        patch.setattr(train_module.PolicyTrainer, "_update", update_pressing_ctrl_c)
        patch.setattr(SimulatedPanda, "stop", stop_and_record)
        with pytest.raises(RunAborted):
            train_policy(config, tmp_path / "run", progress=False)
    assert stops and stops[-1] < AT_REST  # the last stop, the abort's, left the arm at rest
    resumed = train_policy(config, tmp_path / "run", resume=True, progress=False)
    timeless = {"wall_seconds": 0, "robot_hours": 0}
    assert {**resumed, **timeless} == {**whole, **timeless}
    assert (tmp_path / "run" / "policy.msgpack").read_bytes() == (tmp_path / "whole" / "policy.msgpack").read_bytes()
