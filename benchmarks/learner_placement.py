"""Prints the learner-placement table (same as ``cfpred bench learner``).

Usage: python benchmarks/learner_placement.py [--json]
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "learner", *sys.argv[1:]])
