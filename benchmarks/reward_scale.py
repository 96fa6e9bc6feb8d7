"""Prints the auxiliary reward's lambda sweep.

Usage: python benchmarks/reward_scale.py GVF_DIR DATASET_DIR
An alias of `cfpred experiment reward-scale` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "reward-scale", *sys.argv[1:]])
