"""``cfpred bench NAME``: the speed benchmarks, each printing a table (``make bench`` runs them all).

Each benchmark is a module of this package with ``measure(steps) -> figures`` and ``report(figures) -> str``;
its module is imported only when its command runs, so that the command line stays light.
"""

from __future__ import annotations

import importlib

import click

from cfpred.tables import json_line


@click.group()
def bench() -> None:
    """Speed benchmarks that print a table (ratios within one run; absolute times drift)."""


def _add_benchmark(name: str, module: str, summary: str, default_steps: int) -> None:
    """Adds ``cfpred bench NAME``: runs ``cfpred.bench.MODULE.measure(steps)`` and prints its ``report``."""

    @bench.command(name, help=summary)
    @click.option("--steps", type=click.IntRange(min=10), default=default_steps, show_default=True)
    @click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the figures.")
    def run(steps: int, as_json: bool) -> None:
        benchmark = importlib.import_module(f"cfpred.bench.{module}")
        figures = benchmark.measure(steps=steps)
        click.echo(benchmark.report(figures))
        if as_json:
            click.echo(json_line(figures))


_add_benchmark(
    "env", "env_speed", "Env speed on one core: physics, rendering, env steps/s and the ratio to the limit.", 2000
)
_add_benchmark("gvf", "gvf_speed", "GVF training samples/s and inference latency / throughput.", 100)
_add_benchmark(
    "online",
    "online_speed",
    "Online env steps/s: env + GVF alone, the training loop, and bare SB3 / SBX SAC on a toy env.",
    2000,
)
_add_benchmark(
    "pixels",
    "pixel_speed",
    "The end-to-end baseline: CrossQ gradient steps on pixels (unrolled and SBX's loop) and its training loop.",
    400,
)
_add_benchmark(
    "cores",
    "core_sharing",
    "GVF training and the online loop idle and beside a busy process, with cfpred's threads and a thread per core.",
    200,
)
_add_benchmark(
    "learner",
    "learner_placement",
    "The loop's env steps/s with the learner in a child process against a Ray actor on another node.",
    2000,
)
_add_benchmark(
    "collect",
    "collect_speed",
    "A collection in one process and with helpers on the other cores: seconds, speed-up, the same dataset.",
    2000,
)
