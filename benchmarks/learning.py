"""Runs a profile's online stage for several seeds on one offline stage and prints steps to 50 / 80 / 90 %.

Usage: python benchmarks/learning.py [--out runs/learning] [--seeds 0,1,2,3,4] [--profile paper|quick]
    [--algo sac|crossq|tqc] [--image-shift PIXELS]
The dataset and GVF are built once in OUT/offline (seed 0), then one online run per seed in
OUT/seed_S/policy. Every stage resumes when run again, so seeds can run in separate processes (one at a
time with the parallel learner on 2 cores) and a last call with all seeds prints the table. Target of the
online-learning issue: 90 % success over the last 100 episodes within 100k steps on 5 of 5 seeds.
"""

import argparse
from pathlib import Path

from cfpred.experiments.learning import report, run_learning_benchmark
from cfpred.rl.config import ALGORITHMS
from cfpred.threads import use_available_cores

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs/learning"))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--profile", choices=["paper", "quick"], default="paper")
    parser.add_argument("--algo", choices=list(ALGORITHMS), default=None, help="Replace the profile's learner.")
    parser.add_argument("--image-shift", type=int, default=None, help="Replace the GVF's random-shift pad.")
    args = parser.parse_args()
    use_available_cores()  # e.g. one thread under taskset -c 0, as the cfpred CLI does
    seeds = tuple(int(s) for s in args.seeds.split(","))
    print(report(run_learning_benchmark(args.out, seeds, args.profile, args.algo, args.image_shift)))
