"""Prints, per train-policy run, its insertions per window of online steps and its final success rate.

Usage: python benchmarks/success_windows.py RUN_DIR [RUN_DIR ...] [--window 10000]
Reads each run's ``episodes.csv`` only (no model is loaded), so it works on finished and unfinished runs.
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import window_report

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--window", type=int, default=10_000)
    args = parser.parse_args()
    try:
        print(window_report(args.runs, args.window))
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
