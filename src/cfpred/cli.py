"""The ``cfpred`` command and its subcommands."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.group()
@click.version_option(package_name="cfpred")
def cli() -> None:
    """cfpred: counterfactual predictions for robotic RL (simulated Franka peg-in-hole)."""


@cli.command()
@click.option("--controller", "controller_name", type=click.Choice(["pbvs", "random"]), default="pbvs",
              show_default=True, help="Which controller drives the arm.")
@click.option("--episodes", type=click.IntRange(min=1), default=20, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True, help="Episode i uses seed + i.")
@click.option("--video", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the first episodes (eye-in-hand | third-person) to this .gif or .mp4.")
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the results.")
def rollout(controller_name: str, episodes: int, seed: int, video: Path | None, as_json: bool) -> None:
    """Run a controller for seeded episodes and print the success rate."""
    import gymnasium as gym

    from cfpred.controllers import make_controller
    from cfpred.envs import PEG_IN_HOLE_ID
    from cfpred.rollout import run_episodes

    env = gym.make(PEG_IN_HOLE_ID, render_mode="rgb_array" if video else None)
    controller = make_controller(controller_name, seed=seed)  # type: ignore[arg-type]
    try:
        summary = run_episodes(env, controller, episodes, seed=seed, video_path=video)
    except (ValueError, ImportError) as error:
        raise click.UsageError(str(error)) from error
    finally:
        env.close()
    click.echo(f"{controller_name}: success rate {summary.success_rate:.2f} over {summary.episodes} episodes, "
               f"mean {summary.mean_steps:.1f} steps")
    if video is not None:
        click.echo(f"video written to {video}")
    if as_json:
        click.echo(json.dumps({k: v for k, v in summary.to_json().items() if k != "results"}))


@cli.group()
def bench() -> None:
    """Benchmarks that print a table."""


@bench.command("env")
@click.option("--steps", type=click.IntRange(min=100), default=2000, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="End with one JSON line of the figures.")
def bench_env(steps: int, as_json: bool) -> None:
    """Env speed on one core: physics, rendering, env steps/s and the ratio to the limit."""
    from cfpred.bench.env_speed import measure, report

    figures = measure(steps=steps)
    click.echo(report(figures))
    if as_json:
        click.echo(json.dumps(figures))


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``cfpred`` console script."""
    cli.main(args=argv, prog_name="cfpred")
