"""Runs the paper profile for 3 seeds and prints steps to 50 % / 80 % success and the final rate.

Usage: python benchmarks/learning.py [--out runs/learning] [--seeds 0,1,2] [--profile paper|quick]
Hours on 2 CPU cores (see README); every stage resumes when run again.
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import report, run_learning_benchmark

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs/learning"))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--profile", choices=["paper", "quick"], default="paper")
    args = parser.parse_args()
    seeds = tuple(int(s) for s in args.seeds.split(","))
    print(report(run_learning_benchmark(args.out, seeds, args.profile)))
