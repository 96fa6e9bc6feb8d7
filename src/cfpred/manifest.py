"""What a directory is, and the digest of every file in it that decides a later result.

Each directory cfpred writes for later use (a dataset, a GVF or representation model, a policy run, a
run's checkpoint, a pipeline) ends with ``manifest.json``: its kind, whether it is finished, and the
SHA-256 digest of each file that a later stage reads (configs, weights, checkpoints, logs, summaries).
The manifest is written last and whole (:func:`cfpred.files.write_json`), so a directory without one is
unfinished, and a file that does not match its digest was damaged or edited: loading, resuming and
``cfpred verify`` refuse it by name.

Commands that write a directory claim it for their kind first (:func:`claim_output`): an ``--out`` that
holds another kind of directory is refused, so that a run is never written over a model or a dataset.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal, get_args

from cfpred.files import sha256_of, write_json

MANIFEST_FILE = "manifest.json"
FORMAT_VERSION = 1

Kind = Literal["dataset", "gvf", "representation", "run", "checkpoint", "pipeline"]
KINDS: tuple[Kind, ...] = get_args(Kind)

_WHAT = {
    "dataset": "a dataset (`cfpred collect`)",
    "gvf": "a GVF model (`cfpred train-gvf`)",
    "representation": "a representation model (`cfpred train-representation`)",
    "run": "a policy run (`cfpred train-policy`)",
    "checkpoint": "a policy run's checkpoint",
    "pipeline": "a pipeline (`cfpred pipeline`)",
}


class ManifestError(ValueError):
    """A directory's manifest is missing, of another kind, or a file does not match its digest."""


def describe(kind: Kind) -> str:
    """``"a GVF model (`cfpred train-gvf`)"``: what a kind of directory is, for messages."""
    return _WHAT[kind]


def write_manifest(
    directory: Path, kind: Kind, files: Iterable[str], finished: bool = True, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Records the digests of ``files`` (paths relative to ``directory``, as they are on disk now) in
    ``directory/manifest.json``, whole; returns the manifest.

    Raises:
        ValueError: an unknown kind.
        FileNotFoundError: one of ``files`` does not exist.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown directory kind {kind!r}; one of {KINDS}")
    directory = Path(directory)
    digests = {name: sha256_of(directory / name) for name in sorted(set(files))}
    manifest = {
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "finished": finished,
        "files": digests,
        **(extra or {}),
    }
    write_json(directory / MANIFEST_FILE, manifest)
    return manifest


def read_manifest(directory: Path) -> dict[str, Any] | None:
    """The manifest of ``directory``, None when it has none.

    Raises:
        ManifestError: the manifest is not valid JSON or not one this cfpred writes.
    """
    path = Path(directory) / MANIFEST_FILE
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as problem:
        raise ManifestError(f"{path} is not valid JSON ({problem}): the manifest is damaged") from problem
    if (
        not isinstance(manifest, dict)
        or manifest.get("format_version") != FORMAT_VERSION
        or manifest.get("kind") not in KINDS
        or not isinstance(manifest.get("files"), dict)
        or not isinstance(manifest.get("finished"), bool)
    ):
        raise ManifestError(f"{path} is not a manifest of this cfpred (format_version {FORMAT_VERSION}): it was edited")
    return manifest


def check_manifest(
    directory: Path, kind: Kind, finished: bool | None = True, required: Iterable[str] = ()
) -> dict[str, Any]:
    """Checks that ``directory`` is a ``kind`` directory whose listed files all match their digests;
    returns its manifest.

    Args:
        directory: The directory.
        kind: The kind it must be.
        finished: True: it must be finished; False or None: it may be unfinished.
        required: Files the manifest must list (so that dropping one from it does not unprotect it).

    Raises:
        ManifestError: no manifest (the message says what to do), another kind, unfinished when a finished
            one is needed, or a listed file is missing or does not match its digest (named).
    """
    directory = Path(directory)
    manifest = read_manifest(directory)
    if manifest is None:
        raise ManifestError(
            f"{directory} has no {MANIFEST_FILE}: it is not {describe(kind)} of this cfpred, or was not written "
            "to the end (rerun the command that writes it)"
        )
    if manifest["kind"] != kind:
        raise ManifestError(f"{directory} is {describe(manifest['kind'])}, not {describe(kind)}")
    if finished and not manifest["finished"]:
        raise ManifestError(f"{directory} is {describe(kind)} that is not finished yet: run it to the end first")
    unlisted = sorted(set(required) - set(manifest["files"]))
    if unlisted:
        raise ManifestError(f"{directory}/{MANIFEST_FILE} does not list {unlisted}: the manifest was edited")
    for name, digest in manifest["files"].items():
        path = directory / name
        if not path.is_file():
            raise ManifestError(f"{path} is missing: {directory}/{MANIFEST_FILE} lists it")
        if sha256_of(path) != digest:
            raise ManifestError(
                f"{path} does not match the digest in {directory}/{MANIFEST_FILE}: the file was damaged or edited"
            )
    return manifest


def manifest_kind(directory: Path) -> Kind | None:
    """The kind ``directory``'s manifest declares (None without one).

    Raises:
        ManifestError: the manifest is damaged.
    """
    manifest = read_manifest(directory)
    return None if manifest is None else manifest["kind"]


def claim_output(directory: Path, kind: Kind, option: str = "--out") -> None:
    """Refuses ``directory`` as the output of a ``kind`` command when it holds another kind of directory
    (by its manifest, or by the files another kind writes, for directories of an older cfpred).

    Raises:
        ManifestError: ``directory`` holds another kind; the message says which and what to do.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return
    found = manifest_kind(directory) or _legacy_kind(directory)
    if found is not None and found != kind:
        raise ManifestError(
            f"{option} {directory} holds {describe(found)}; {describe(kind)} cannot be written there: "
            f"choose another {option}"
        )


def _legacy_kind(directory: Path) -> Kind | None:
    """The kind of a directory without a manifest, from the files each kind writes (None: none of them)."""
    if (directory / "data" / "metadata.json").is_file():
        return "dataset"
    if (directory / "report" / "summary.json").is_file() or (directory / "policy").is_dir():
        return "pipeline"
    config_file = directory / "config.json"
    if not config_file.is_file():
        return None
    try:
        config = json.loads(config_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(config, dict):
        return None
    if "questions" in config:
        return "gvf"
    if "kind" in config.get("network", {}):
        return "representation"
    if "config" in config:
        return "run"
    return None
