"""Replays a trained policy and prints where each episode ended and how wrong psi was there.

Usage: python benchmarks/policy_replay.py RUN_DIR [--episodes 30] [--seed 0] [--gvf OTHER_GVF_DIR ...]
An alias of `cfpred experiment policy-replay` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "policy-replay", *sys.argv[1:]])
