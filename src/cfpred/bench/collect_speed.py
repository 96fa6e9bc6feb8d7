"""Speed of a simulator collection in one process and with helpers on the other cores (``cfpred.data.ahead``).

The collection is the paper profile's (its controllers, handovers and 84 x 84 images) at a budget of
``steps`` transitions per controller, collected once per worker count into a scratch directory, side by
side in one run; the table gives each count's seconds (episodes and the dataset's assembly), its speed
ratio to one process, and whether its dataset is the one process's, episode for episode (the digests).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from cfpred.data import collect, load_dataset
from cfpred.data.dataset import DIGESTS_KEY
from cfpred.tables import format_table


def measure(steps: int) -> dict[str, Any]:
    """Seconds and datasets of one collection of ``steps`` transitions per controller per worker count (1, and
    each count up to the cores of this process's affinity)."""
    from cfpred.experiments.pipeline import PROFILES

    config = dataclasses.replace(PROFILES["paper"].collection, transitions_per_controller=steps)
    cores = len(os.sched_getaffinity(0))
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for workers in range(1, cores + 1):
            out = Path(scratch) / f"workers_{workers}"
            start = time.perf_counter()
            collect(out, config, progress=False, workers=workers)
            seconds = time.perf_counter() - start
            dataset = load_dataset(out)
            rows.append(
                {
                    "workers": workers,
                    "seconds": seconds,
                    "episodes": dataset.num_episodes,
                    "transitions": dataset.num_transitions,
                    "digests": dataset.metadata[DIGESTS_KEY],
                }
            )
    alone = rows[0]
    return {
        "transitions_per_controller": steps,
        "cores": cores,
        "runs": [
            {
                **{key: value for key, value in row.items() if key != "digests"},
                "ratio": alone["seconds"] / row["seconds"],
                "same_dataset": row["digests"] == alone["digests"],
            }
            for row in rows
        ],
    }


def report(figures: dict[str, Any]) -> str:
    """The table of :func:`measure`'s figures."""
    rows = [
        [
            run["workers"],
            f"{run['seconds']:.1f}",
            f"{run['transitions'] / run['seconds']:.0f}",
            f"{run['ratio']:.2f}",
            "yes" if run["same_dataset"] else "NO",
        ]
        for run in figures["runs"]
    ]
    title = (
        f"The paper profile's collection at {figures['transitions_per_controller']:,} transitions per controller, "
        f"{figures['runs'][0]['episodes']} episodes, on {figures['cores']} cores"
    )
    table = format_table(["workers", "seconds", "transitions/s", "speed-up", "the same dataset"], rows)
    return f"{title}\n{table}"
