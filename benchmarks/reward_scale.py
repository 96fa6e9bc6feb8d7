"""Prints the auxiliary-reward lambda sweep. Usage: python benchmarks/reward_scale.py GVF_DIR DATASET_DIR"""

import sys
from pathlib import Path

from cfpred.experiments.reward_scale import report, sweep

if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    print(report(sweep(Path(sys.argv[1]), Path(sys.argv[2]))))
