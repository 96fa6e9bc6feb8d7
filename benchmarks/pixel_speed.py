"""Prints the end-to-end baseline's cost tables (as ``cfpred bench pixels``): python benchmarks/pixel_speed.py"""

import sys

from cfpred.cli import main

if __name__ == "__main__":
    main(["bench", "pixels", *sys.argv[1:]])
