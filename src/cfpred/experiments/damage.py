"""Damaged and edited files: does anything cfpred wrote get read back other than as it was written?

*Damages.* Copies of a finished directory (a dataset, a GVF model, a policy run, a pipeline) each get one
byte inverted, in a file drawn uniformly from the directory's protected files (every file its manifest
lists, the manifest itself, a GVF's ``checkpoint.pt``) at a uniform offset, and are read back as a later
stage reads them. A copy is *detected* when reading refuses it, *harmless* when it reads back exactly the
original, and *silently accepted* otherwise: the number that must be 0.

*Edits.* The same, with hand edits that keep each file well-formed (a config's setting, a summary's rate,
a truncated log, a checkpoint's step count, a manifest's kind): each must be refused.

A GVF's ``checkpoint.pt`` is read back by resuming: the model is removed, as a kill before it was written
leaves the directory, and ``train-gvf`` runs again; its result is the model.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cfpred.manifest import MANIFEST_FILE, read_manifest
from cfpred.rl.run_dir import CONFIG_FILE, EPISODES_FILE, EVAL_FILE, POLICY_FILE, SUMMARY_FILE
from cfpred.seeding import stream_rng

Reader = Callable[[Path], Any]


def protected_files(directory: Path) -> list[Path]:
    """The files of ``directory`` (and of a run's checkpoint) that decide a later result, relative to it."""
    manifest = read_manifest(directory)
    assert manifest is not None, f"{directory} has no manifest"
    files = {Path(name) for name in manifest["files"]} | {Path(MANIFEST_FILE)}
    checkpoint = read_manifest(directory / "checkpoint") if (directory / "checkpoint").is_dir() else None
    if checkpoint is not None:
        files |= {Path("checkpoint") / name for name in checkpoint["files"]}
    if (directory / "checkpoint.pt").is_file():
        files.add(Path("checkpoint.pt"))
    return sorted(files)


def same(a: Any, b: Any) -> bool:
    """Whether two results are equal: arrays element by element (NaN equal to NaN), lists item by item."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=True)
        )
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return bool(a == b)


def read_dataset(directory: Path) -> list[Any]:
    """A dataset as the GVF learner reads it: its arrays and metadata."""
    from cfpred.data import load_dataset

    dataset = load_dataset(directory)
    arrays = [dataset.actions, dataset.rewards, *dataset.observations.values(), *dataset.infos.values()]
    metadata = sorted((key, str(value)) for key, value in dataset.metadata.items())
    return [*arrays, dataset.episode_controllers, dataset.episode_seeds, metadata]


def read_gvf(directory: Path) -> list[Any]:
    """A GVF model as a policy run reads it: its weights and its config."""
    from cfpred.gvf import load
    from cfpred.gvf.model import read_config

    weights = [tensor.numpy() for tensor in load(directory).state_dict().values()]
    return [*weights, json.dumps(read_config(directory), sort_keys=True)]


def resume_gvf(directory: Path) -> list[Any]:
    """Removes the finished model (a kill before it was written leaves the checkpoint alone), resumes the
    training from ``checkpoint.pt`` with its recorded settings, and reads the model it writes."""
    from cfpred.data import load_dataset
    from cfpred.gvf import GVFTrainConfig, train_gvf
    from cfpred.gvf.model import read_config
    from cfpred.gvf.questions import GVFQuestions

    config = read_config(directory)
    for name in ("model.pt", "config.json", MANIFEST_FILE):
        (directory / name).unlink()
    dataset_path = config["dataset"]["path"]
    train_gvf(
        load_dataset(dataset_path),
        directory,
        GVFTrainConfig(**config["training"]),
        GVFQuestions.from_config(config["questions"]),
        dataset_path,
        progress=False,
    )
    return read_gvf(directory)


def read_run(directory: Path) -> list[Any]:
    """A finished policy run as a report and ``policy-replay`` read it: checked to be finished and intact,
    then its files' contents."""
    from cfpred.rl.run_dir import check_finished_run

    check_finished_run(directory)
    names = (CONFIG_FILE, SUMMARY_FILE, EPISODES_FILE, EVAL_FILE, POLICY_FILE)
    return [(directory / name).read_bytes() for name in names if (directory / name).is_file()]


def read_pipeline(directory: Path) -> list[Any]:
    """A finished pipeline's report as its summary is read: verified, then the report's files."""
    from cfpred.verify import verify_path

    verify_path(directory)
    return [(directory / "report" / name).read_bytes() for name in ("summary.json", "gvf_evaluation.json")]


def _outcome(copy: Path, read: Reader, expected: Any) -> str:
    """``detected``, ``harmless`` or ``silently accepted`` (see the module docstring)."""
    try:
        found = read(copy)
    except (ValueError, FileNotFoundError, KeyError):
        return "detected"
    return "harmless" if same(found, expected) else "silently accepted"


def damage_trials(
    kind: str, original: Path, read: Reader, work: Path, trials: int, seed: int, files: list[Path] | None = None
) -> dict[str, Any]:
    """``trials`` copies of ``original``, each with one byte of one of ``files`` (default: every protected
    file, :func:`protected_files`) inverted, read back."""
    expected = read(_copy(original, work / f"{kind}-reference"))
    files = files or protected_files(original)
    rng = stream_rng(seed, f"damage-{kind}")
    counts = {"detected": 0, "harmless": 0, "silently accepted": 0}
    silent: list[str] = []
    for trial in range(trials):
        copy = _copy(original, work / f"{kind}-damaged-{trial}")
        target = copy / files[int(rng.integers(len(files)))]
        data = bytearray(target.read_bytes())
        offset = int(rng.integers(len(data)))
        data[offset] ^= 0xFF
        target.write_bytes(bytes(data))
        outcome = _outcome(copy, read, expected)
        counts[outcome] += 1
        if outcome == "silently accepted":
            silent.append(f"{target.relative_to(copy)} at byte {offset}")
        shutil.rmtree(copy)
    return {"kind": kind, "trials": trials, "files": len(files), **counts, "silent": silent}


def _copy(original: Path, copy: Path) -> Path:
    shutil.rmtree(copy, ignore_errors=True)
    shutil.copytree(original, copy, symlinks=True)
    return copy


def _edit_json(path: Path, change: Callable[[Any], None]) -> None:
    value = json.loads(path.read_text())
    change(value)
    path.write_text(json.dumps(value, indent=2))


def _edit_csv(path: Path, change: Callable[[list[dict[str, str]]], list[dict[str, str]]]) -> None:
    with open(path) as file:
        rows = list(csv.DictReader(file))
    rows = change(rows)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    path.write_text(buffer.getvalue())


def _set(keys: tuple[Any, ...], value: Any) -> Callable[[Any], None]:
    def change(document: Any) -> None:
        for key in keys[:-1]:
            document = document[key]
        document[keys[-1]] = value(document[keys[-1]]) if callable(value) else value

    return change


def _edit_embedded_json(path: Path, key: str, change: Callable[[Any], None]) -> None:
    """Edits a JSON string stored inside a JSON document (a dataset's env kwargs and collection config)."""

    def inner(document: Any) -> None:
        value = json.loads(document[key])
        change(value)
        document[key] = json.dumps(value)

    _edit_json(path, inner)


def _edit_episode_attribute(directory: Path) -> None:
    import h5py

    with h5py.File(directory / "data" / "main_data.hdf5", "r+") as file:
        attributes = file["episode_0"].attrs
        attributes["controller"] = "random" if attributes.get("controller") == "pbvs" else "pbvs"


def _flip_bool(value: Any) -> Any:
    return not value


EDITS: dict[str, list[tuple[str, Callable[[Path], None]]]] = {
    "dataset": [
        (
            "env kwargs: randomize_slot",
            lambda d: _edit_embedded_json(
                d / "data/metadata.json", "cfpred_env_kwargs", _set(("randomize_slot",), _flip_bool)
            ),
        ),
        (
            "collection config: seed",
            lambda d: _edit_embedded_json(
                d / "data/metadata.json", "cfpred_collection_config", _set(("seed",), lambda s: s + 1)
            ),
        ),
        ("total_episodes", lambda d: _edit_json(d / "data/metadata.json", _set(("total_episodes",), lambda n: n - 1))),
        ("an episode's controller", _edit_episode_attribute),
        ("manifest: kind", lambda d: _edit_json(d / MANIFEST_FILE, _set(("kind",), "gvf"))),
    ],
    "GVF model": [
        (
            "dataset env kwargs: randomize_slot",
            lambda d: _edit_json(d / "config.json", _set(("dataset", "env_kwargs", "randomize_slot"), _flip_bool)),
        ),
        ("questions: gammas", lambda d: _edit_json(d / "config.json", _set(("questions", "gammas", 3), 0.99))),
        ("demon: std", lambda d: _edit_json(d / "config.json", _set(("questions", "demon", "std"), 0.5))),
        ("training: correction", lambda d: _edit_json(d / "config.json", _set(("training", "correction"), "none"))),
        ("holdout episodes", lambda d: _edit_json(d / "config.json", _set(("holdout_episodes",), []))),
        ("manifest: finished", lambda d: _edit_json(d / MANIFEST_FILE, _set(("finished",), False))),
        ("manifest: a digest", lambda d: _edit_json(d / MANIFEST_FILE, _set(("files", "model.pt"), "0" * 64))),
        ("manifest removed", lambda d: (d / MANIFEST_FILE).unlink()),
    ],
    "policy run": [
        ("config: lam", lambda d: _edit_json(d / CONFIG_FILE, _set(("config", "lam"), lambda v: v * 2))),
        ("config: seed", lambda d: _edit_json(d / CONFIG_FILE, _set(("config", "seed"), lambda v: v + 1))),
        ("config: GVF hash", lambda d: _edit_json(d / CONFIG_FILE, _set(("gvf_model_hash",), "0" * 16))),
        (
            "summary: final success rate",
            lambda d: _edit_json(d / SUMMARY_FILE, _set(("final_success_rate_100",), 1.0)),
        ),
        ("summary: steps to 80 %", lambda d: _edit_json(d / SUMMARY_FILE, _set(("steps_to_80",), 100))),
        ("episodes.csv truncated", lambda d: _edit_csv(d / EPISODES_FILE, lambda rows: rows[:-1])),
        (
            "episodes.csv: a return",
            lambda d: _edit_csv(d / EPISODES_FILE, lambda rows: [{**rows[0], "return": "99.0"}, *rows[1:]]),
        ),
        (
            "eval.csv: a success rate",
            lambda d: _edit_csv(d / EVAL_FILE, lambda rows: [{**rows[0], "success_rate": "1.0"}, *rows[1:]]),
        ),
        (
            "checkpoint state: steps",
            lambda d: _edit_json(d / "checkpoint/state.json", _set(("steps",), lambda v: v - 100)),
        ),
        (
            "checkpoint state: an episode's return",
            lambda d: _edit_json(d / "checkpoint/state.json", _set(("episodes", 0, "return"), 99.0)),
        ),
        ("checkpoint manifest removed", lambda d: (d / "checkpoint" / MANIFEST_FILE).unlink()),
        ("manifest: kind", lambda d: _edit_json(d / MANIFEST_FILE, _set(("kind",), "pipeline"))),
        ("manifest: finished", lambda d: _edit_json(d / MANIFEST_FILE, _set(("finished",), False))),
        ("episodes.csv: a row duplicated", lambda d: _edit_csv(d / EPISODES_FILE, lambda rows: [rows[0], *rows])),
    ],
    "pipeline": [
        ("summary: profile", lambda d: _edit_json(d / "report/summary.json", _set(("profile",), "paper"))),
        ("summary: policy rate", lambda d: _edit_json(d / "report/summary.json", _set(("policy", "steps"), 0))),
        (
            "GVF evaluation: an R^2",
            lambda d: _edit_json(d / "report/gvf_evaluation.json", _set(("models", 0, "per_gamma", 0, "r2"), 1.0)),
        ),
        ("manifest: a file dropped", lambda d: _edit_json(d / MANIFEST_FILE, lambda m: m["files"].popitem())),
    ],
}
"""The hand edits per directory kind: (what, how). Each keeps the file well-formed; each must be refused,
or read back as the original (an edit that changes nothing that is read)."""


def edit_trials(kind: str, original: Path, read: Reader, work: Path) -> dict[str, Any]:
    """Every edit of :data:`EDITS` for ``kind``, each on its own copy of ``original``, read back."""
    expected = read(_copy(original, work / f"{kind}-reference"))
    counts = {"detected": 0, "harmless": 0, "silently accepted": 0}
    silent: list[str] = []
    for index, (what, edit) in enumerate(EDITS[kind]):
        copy = _copy(original, work / f"{kind}-edited-{index}")
        edit(copy)
        outcome = _outcome(copy, read, expected)
        counts[outcome] += 1
        if outcome == "silently accepted":
            silent.append(what)
        shutil.rmtree(copy)
    return {"kind": kind, "trials": len(EDITS[kind]), **counts, "silent": silent}
