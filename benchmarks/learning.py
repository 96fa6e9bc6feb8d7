"""Runs a profile's online stage for several policy seeds on one or more offline stages and prints steps to
50 / 80 / 90 %, with the offline stage's share of the variance when there are several.

Usage: python benchmarks/learning.py [--out runs/learning] [--seeds 0,1,2,3,4] [--offline-seeds 0,1,2]
    [--profile paper|quick] [--algo sac|crossq|tqc] [--image-shift PIXELS]
An alias of `cfpred experiment learning` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["experiment", "learning", *sys.argv[1:]])
