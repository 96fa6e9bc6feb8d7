"""Prints, per train-policy run, its insertions per window of online steps and its final success rate.

Usage: python benchmarks/success_windows.py RUN_DIR [RUN_DIR ...] [--window 10000]
An alias of `cfpred experiment success-windows` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "success-windows", *sys.argv[1:]])
