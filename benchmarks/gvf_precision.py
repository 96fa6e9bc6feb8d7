"""Prints the GVF's gamma = 0 position error by distance to the target.

Usage: python benchmarks/gvf_precision.py GVF_DIR DATASET_DIR
An alias of `cfpred experiment gvf-precision` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "gvf-precision", *sys.argv[1:]])
