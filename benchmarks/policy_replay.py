"""Replays a trained policy and prints where each episode ended and how wrong psi was there.

Usage: python benchmarks/policy_replay.py RUN_DIR [--episodes 30] [--seed 0] [--gvf OTHER_GVF_DIR ...]
(see ``cfpred.experiments.policy_replay``; about 2 s per episode on one core).
"""

import argparse
from pathlib import Path

from cfpred.experiments.policy_replay import replay_policy, report
from cfpred.threads import use_available_cores

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--gvf",
        type=Path,
        action="append",
        default=[],
        help="another GVF model to score on the same states (repeatable)",
    )
    args = parser.parse_args()
    use_available_cores()
    print(report(replay_policy(args.run_dir, args.episodes, args.seed, other_gvfs=tuple(args.gvf))))
