"""Prints how PBVS episodes end under the safety monitor's torque stop at several thresholds.

Usage: python benchmarks/safety_thresholds.py [--scales 1,1.5,2,2.5,3] [--episodes 30] [--seed 10] [--json FILE]
An alias of `cfpred robot safety-study` (its --help lists the options); the code is in the cfpred package.
"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["robot", "safety-study", *sys.argv[1:]])
