"""Kills each long job at random moments and damages datasets and models; prints what survived.

Usage: python benchmarks/faults.py [--work runs/faults] [--kills 20] [--damages 50] [--seed 0]
An alias of `cfpred experiment faults` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "faults", *sys.argv[1:]])
