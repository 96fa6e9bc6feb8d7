"""Prints a sweep's table: steps to 50 / 80 / 90 %, final and deterministic-evaluation rates, per config and seed.

Usage: python benchmarks/sweep_table.py results/online_sweep [--plot docs/online_sweep.png]
Reads ``ROOT/CONFIG/seed_S/summary.json`` (and, for the plot, ``episodes.csv``) only: the committed outputs
of ``cfpred train-policy`` runs. The plot draws each run's success rate of the last 100 episodes.
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import sweep_report
from cfpred.experiments.pipeline import plot_success_curves

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    parser.add_argument("--plot", type=Path, default=None, help="Also draw every run's curve into this PNG.")
    args = parser.parse_args()
    try:
        print(sweep_report(args.root))
    except FileNotFoundError as error:
        parser.error(str(error))
    if args.plot is not None:
        runs = {f"{run.parent.name} {run.name}": run for run in sorted(args.root.glob("*/seed_*"))}
        plot_success_curves(runs, args.plot, f"success rate of the last 100 episodes: {args.root.name}")
        print(f"plot written to {args.plot}")
