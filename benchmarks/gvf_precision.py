"""Prints the GVF's gamma = 0 position error by distance to the target.

Usage: python benchmarks/gvf_precision.py GVF_DIR DATASET_DIR (about a minute on one core for 3,000 transitions)
"""

import sys
from pathlib import Path

from cfpred.experiments.precision import position_error_by_distance, report

if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    print("GVF position error (gamma = 0 outputs vs the logged next relative pose), 3,000 dataset transitions")
    print(report(position_error_by_distance(Path(sys.argv[1]), Path(sys.argv[2]))))
