"""Prints a sweep's table: steps to 50 / 80 / 90 %, final and deterministic-evaluation rates, per config and seed.

Usage: python benchmarks/sweep_table.py results/online_sweep
Reads ``ROOT/CONFIG/seed_S/summary.json`` only (the committed outputs of ``cfpred train-policy`` runs).
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import sweep_report

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    args = parser.parse_args()
    try:
        print(sweep_report(args.root))
    except FileNotFoundError as error:
        parser.error(str(error))
