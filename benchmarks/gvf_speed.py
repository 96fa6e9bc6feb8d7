"""Prints the GVF speed table (same as ``cfpred bench gvf``). Usage: python benchmarks/gvf_speed.py [--json]"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "gvf", *sys.argv[1:]])
