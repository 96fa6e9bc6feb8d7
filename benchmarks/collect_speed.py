"""Prints the collection speed table (same as ``cfpred bench collect``). Usage: python benchmarks/collect_speed.py
[--steps TRANSITIONS_PER_CONTROLLER] [--json]"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "collect", *sys.argv[1:]])
