"""Prints a sweep's table (steps to 50 / 80 / 90 %, final and deterministic rates) per config and seed.

Usage: python benchmarks/sweep_table.py ROOT [--plot PNG]
An alias of `cfpred experiment sweep-table` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "sweep-table", *sys.argv[1:]])
