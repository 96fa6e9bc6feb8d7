"""Prints the env speed table (same as ``cfpred bench env``). Usage: python benchmarks/env_speed.py [--json]"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "env", *sys.argv[1:]])
