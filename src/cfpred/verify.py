"""``cfpred verify PATH``: is a dataset, a model, a policy run or a pipeline what was written, bit for bit?

Every directory cfpred writes for later use ends with a manifest (:mod:`cfpred.manifest`): its kind and the
SHA-256 digest of each file that decides a later result (configs, weights, checkpoints, logs, summaries).
Loading and resuming check them; this checks them without loading anything else, and says which kind of
directory it found.
"""

from __future__ import annotations

from pathlib import Path

from cfpred.manifest import MANIFEST_FILE, Kind, ManifestError, check_manifest, describe, read_manifest

PIPELINE_REPORT_FILES = ("report/summary.json", "report/gvf_evaluation.json")
"""The report files a finished pipeline's manifest lists."""


def directory_kind(path: Path) -> Kind:
    """The kind ``path``'s manifest declares: ``dataset``, ``gvf``, ``representation``, ``run`` or ``pipeline``.

    Raises:
        ValueError: ``path`` has no manifest (not cfpred's, unfinished, or of an older cfpred), or it is damaged.
    """
    manifest = read_manifest(Path(path))
    if manifest is None:
        raise ManifestError(
            f"{path} is none of what cfpred writes (a dataset, a GVF or representation model, a policy run or a "
            f"pipeline, each with its {MANIFEST_FILE}), or it was not written to the end, or by an older cfpred"
        )
    return manifest["kind"]


def verify_path(path: Path) -> str:
    """Checks ``path`` against its digests; returns a one-line report.

    Raises:
        ValueError: the directory is not cfpred's, or a file does not match its digest (the message says
            which); ``cfpred.data.DatasetError``, ``GVFModelError`` and ``RepresentationError`` are ValueErrors.
        FileNotFoundError: a file the directory needs is missing.
    """
    path = Path(path)
    kind = directory_kind(path)
    if kind == "dataset":
        from cfpred.data import load_dataset

        dataset = load_dataset(path)
        return (
            f"dataset {path}: {dataset.num_episodes} episodes, {dataset.num_transitions} transitions, "
            "its files match their digests and every value is finite"
        )
    if kind == "gvf":
        from cfpred.gvf import load

        load(path)
        return f"GVF model {path}: its weights and config match their digests"
    if kind == "representation":
        from cfpred.representations.model import load as load_representation

        _, config = load_representation(path)
        return f"{config['network']['kind']} model {path}: its weights and config match their digests"
    if kind == "run":
        return _verify_run(path)
    if kind == "pipeline":
        manifest = check_manifest(path, "pipeline", finished=None)
        if manifest["finished"]:
            check_manifest(path, "pipeline", required=PIPELINE_REPORT_FILES)
        state = "finished" if manifest["finished"] else "not finished yet"
        return f"pipeline {path} ({state}): its {len(manifest['files'])} report files match their digests"
    raise ManifestError(f"{path} is {describe(kind)}, which `cfpred verify` checks only inside its run")


def _verify_run(path: Path) -> str:
    """:func:`verify_path` of a policy run: finished (every file) or not (config, checkpoint, logs)."""
    from cfpred.rl.run_dir import check_checkpoint, check_finished_run, check_unfinished_logs, complete_checkpoint

    manifest = check_manifest(path, "run", finished=None)
    if manifest["finished"]:
        check_finished_run(path)
        return f"policy run {path} (finished): its config, logs, policy, summary and checkpoint match their digests"
    checkpoint = complete_checkpoint(path)
    if checkpoint is None:
        return f"policy run {path} (not finished, no checkpoint yet): its config matches its digest"
    state = check_checkpoint(checkpoint)
    check_unfinished_logs(path)
    return (
        f"policy run {path} (not finished): its config and its checkpoint at step {state['steps']} match their "
        "digests, its logs are the checkpoint's"
    )
