"""Speed of offline GVF learning and of GVF inference on this machine's cores.

Training: samples per second of the full update (discriminator step plus importance-resampled TD step,
batch 128) on real 84 x 84 data. Inference: latency of one observation (the online case, once per env
step) and throughput at batch 256. The issue's target: at most 2 ms per 84 x 84 frame.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.data import CollectionConfig, collect, load_dataset
from cfpred.gvf import GVFLearner, GVFTrainConfig
from cfpred.tables import format_table
from cfpred.threads import use_available_cores


def mean_seconds(function: Callable[[], Any], repeats: int) -> float:
    """Seconds per call of ``function`` over ``repeats`` calls, after one call to warm up."""
    function()  # warm-up
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - start) / repeats


def corrected_learner(dataset: Any, out: Path, steps: int, seed: int = 0) -> GVFLearner:
    """A GVF learner on ``dataset`` (writing into ``out``) past its warm-up, so that :func:`full_update` is
    the corrected update Algorithm 1 runs, with no checkpoint or rho refresh within ``steps``."""
    config = GVFTrainConfig(
        steps=steps, discriminator_warmup_steps=0, checkpoint_interval=10**9, rho_refresh_interval=10**9, seed=seed
    )
    learner = GVFLearner(dataset, out, config)
    learner.step = 1  # past the warm-up: the full corrected update
    learner.refresh_all_rho()
    return learner


def full_update(learner: GVFLearner) -> None:
    """One training update: the discriminator's step, then the importance-resampled TD step."""
    learner.discriminator_update()
    learner.gvf_update()


def measure(steps: int = 100, runs: int = 4, seed: int = 0) -> dict[str, Any]:
    """Collects a small real dataset, times ``steps`` training updates and inference; returns the figures."""
    threads = use_available_cores()
    with tempfile.TemporaryDirectory() as scratch:
        dataset = load_dataset(collect(Path(scratch) / "data", CollectionConfig(runs=runs, seed=seed), progress=False))
        learner = corrected_learner(dataset, Path(scratch) / "model", steps, seed)
        update_time = mean_seconds(lambda: full_update(learner), steps)
        model = learner.model.eval()
        rows = {key: dataset.observations[key] for key in ("image", "joints", "prev_action")}
        single = {key: value[0] for key, value in rows.items()}
        batch_index = np.arange(256) % len(rows["joints"])
        batch = {key: value[batch_index] for key, value in rows.items()}
        latency = mean_seconds(lambda: model.predict(single), 500)
        batch_time = mean_seconds(lambda: model.predict(batch), 20)
    return {
        "threads": threads,
        "batch_size": learner.config.batch_size,
        "train_updates_per_s": 1.0 / update_time,
        "train_samples_per_s": learner.config.batch_size / update_time,
        "inference_latency_ms_batch_1": latency * 1e3,
        "inference_frames_per_s_batch_256": 256 / batch_time,
        "parameters": sum(p.numel() for p in model.parameters()),
    }


def report(figures: dict[str, Any]) -> str:
    """The benchmark table."""
    rows = [
        ["training updates/s (discriminator + IR TD, batch 128)", figures["train_updates_per_s"], ""],
        ["training samples/s", figures["train_samples_per_s"], ""],
        ["inference latency, batch 1 (ms per 84 x 84 frame)", figures["inference_latency_ms_batch_1"], "<= 2 ms"],
        ["inference throughput, batch 256 (frames/s)", figures["inference_frames_per_s_batch_256"], ""],
        ["GVF network parameters", float(figures["parameters"]), ""],
    ]
    return f"GVF speed on {figures['threads']} CPU threads\n" + format_table(["measure", "value", "target"], rows)
