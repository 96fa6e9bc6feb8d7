"""franky-sim as the Franka driver's test partner: a libfranka-protocol server with MuJoCo physics on a
loopback address, started in its own process and stopped by its process id.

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


def start_server(log_dir: Path, attempts: int = 3) -> FrankySim:
    """Starts ``franky-sim -s mujoco`` on a free loopback address of this process's block, its output in
    ``log_dir`` (a file, not a pipe, which a server that nobody reads would fill and block on).

    Raises:
        RuntimeError: no server came up in ``attempts`` tries of :data:`START_TIMEOUT` each.
    """
    hosts = (host for host in _addresses() if _is_free(host))
    for _ in range(attempts):
        host = next(hosts)
        log = log_dir / f"franky-sim-{host}.log"
        with log.open("w") as output:
            process = subprocess.Popen(
                [sys.executable, "-m", "franky_sim.run_server", "-s", "mujoco", "--hostname", host],
                stdout=output,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,  # its own process group, so that stop() ends it and nothing else
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
        server = FrankySim(host, process)
        if _await_address(process, log, START_TIMEOUT) == host:
            return server
        server.stop()
    raise RuntimeError(f"franky-sim did not start in {attempts} tries")


@contextlib.contextmanager
def running_server(log_dir: Path) -> Iterator[FrankySim]:
    """A server for the ``with`` block, stopped at its end."""
    server = start_server(log_dir)
    try:
        yield server
    finally:
        server.stop()
