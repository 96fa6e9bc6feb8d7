"""franky-sim (``pip install 'cfpred[franky-sim]'``), a libfranka-protocol server with MuJoCo physics, as
the Franka driver's partner in tests, the dry run and the fault suite: on a loopback address, started in its
own process and stopped by its process id.

Each server binds the robot and gripper ports of one 127.x.y.z address; :func:`start_server` takes the
first address of this process's block that no other server holds, so that two pytest-xdist workers never
meet.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

START_TIMEOUT = 60.0
"""Seconds a server may take to print its address (it compiles its MuJoCo model first)."""
STOP_TIMEOUT = 10.0
"""Seconds a server may take to end after SIGINT before it is killed."""
ROBOT_PORT = 1337
"""libfranka's command port (franky-sim binds it on its address)."""
_LAUNCHER = """
import ctypes, os, runpy, signal, sys
ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (linux/prctl.h): die with the starting process
if os.getppid() == 1:
    sys.exit("the process that started franky-sim has ended")
sys.argv[0] = "franky-sim"
runpy.run_module("franky_sim.run_server", run_name="__main__", alter_sys=True)
"""
"""Runs franky-sim's command line in a process that gets SIGKILL when the process that started it dies, so
that a killed test or suite leaves no server behind."""


@dataclasses.dataclass
class FrankySim:
    """A running franky-sim server: ``host`` to connect to, ``process`` to stop (or kill, in fault tests)."""

    host: str
    process: subprocess.Popen[str]

    def kill(self) -> None:
        """Kills the server at once, as a lost robot would look to the client."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(STOP_TIMEOUT)

    def stop(self) -> None:
        """Stops the server (SIGINT, then SIGKILL after :data:`STOP_TIMEOUT`), leaving no process behind."""
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGINT)
            try:
                self.process.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                self.kill()


def _addresses() -> Iterator[str]:
    """This process's block of loopback addresses: 127.<pid's two low bytes>.<2..254>."""
    pid = os.getpid()
    for z in range(2, 255):
        yield f"127.{(pid >> 8) % 254 + 1}.{pid % 256}.{z}"


def _is_free(host: str) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, ROBOT_PORT))
        except OSError:
            return False
    return True


def _await_address(process: subprocess.Popen[str], log: Path, timeout: float) -> str | None:
    """Reads the server's log until it names its address; None if the server ends or times out first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        for line in log.read_text().splitlines():
            if line.startswith("Connect to the server using"):
                return line.split("'")[1]
        time.sleep(0.1)
    return None


def _float_over_all_cores(pid: int) -> None:
    """Lets the server run on any core, not only the caller's (a child inherits its parent's affinity).

    A robot's controller is another computer; here it shares the machine, and libfranka's real-time busy
    wait for the next state, on the client's core, would starve a server confined there.
    """
    with contextlib.suppress(OSError):
        os.sched_setaffinity(pid, range(os.cpu_count() or 1))


def start_server(log_dir: Path, attempts: int = 3, host: str | None = None) -> FrankySim:
    """Starts ``franky-sim -s mujoco`` on ``host``, or on a free loopback address of this process's block,
    its output in ``log_dir`` (a file, not a pipe, which a server that nobody reads would fill and block on).

    Raises:
        RuntimeError: no server came up in ``attempts`` tries of :data:`START_TIMEOUT` each.
    """
    hosts = iter([host] * attempts) if host is not None else (free for free in _addresses() if _is_free(free))
    for _ in range(attempts):
        host = next(hosts)
        log = log_dir / f"franky-sim-{host}.log"
        with log.open("w") as output:
            process = subprocess.Popen(
                [sys.executable, "-c", _LAUNCHER, "-s", "mujoco", "--hostname", host],
                stdout=output,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,  # its own process group, so that stop() ends it and nothing else
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
        _float_over_all_cores(process.pid)
        server = FrankySim(host, process)
        if _await_address(process, log, START_TIMEOUT) == host:
            return server
        server.stop()
        time.sleep(1.0)  # an address a killed server held may take a moment to be free
    raise RuntimeError(f"franky-sim did not start in {attempts} tries")


@contextlib.contextmanager
def running_server(log_dir: Path) -> Iterator[FrankySim]:
    """A server for the ``with`` block, stopped at its end."""
    server = start_server(log_dir)
    try:
        yield server
    finally:
        server.stop()
