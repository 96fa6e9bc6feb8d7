"""Prints the online throughput table (same as ``cfpred bench online``). Usage: python benchmarks/online_speed.py"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "online", *sys.argv[1:]])
