"""Runs the paper profile for 3 seeds and prints steps to 50 % / 80 % success and the final rate.

Usage: python benchmarks/learning.py [--out runs/learning] [--seeds 0,1,2] [--profile paper|quick]
About 30 minutes per seed and core (see README); every stage resumes when run again, so seeds can run
in parallel processes (``taskset -c 0 ... --seeds 0`` beside ``taskset -c 1 ... --seeds 1``) once the
offline stage exists, and a last call with all seeds prints the table.
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import report, run_learning_benchmark
from cfpred.threads import use_available_cores

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs/learning"))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--profile", choices=["paper", "quick"], default="paper")
    args = parser.parse_args()
    use_available_cores()  # e.g. one thread under taskset -c 0, as the cfpred CLI does
    seeds = tuple(int(s) for s in args.seeds.split(","))
    print(report(run_learning_benchmark(args.out, seeds, args.profile)))
