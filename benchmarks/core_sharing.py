"""Prints the core-sharing table (same as ``cfpred bench cores``). Usage: python benchmarks/core_sharing.py [--json]"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "cores", *sys.argv[1:]])
