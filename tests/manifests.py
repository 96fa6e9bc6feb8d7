"""Re-sealing a directory after a test edits it on purpose, as a cfpred that wrote it that way would have."""

from __future__ import annotations

from pathlib import Path

from cfpred.manifest import read_manifest, write_manifest


def reseal(directory: Path) -> None:
    """Rewrites ``directory``'s manifest over its files as they are now (same kind, files and state)."""
    manifest = read_manifest(directory)
    assert manifest is not None, f"{directory} has no manifest to reseal"
    write_manifest(directory, manifest["kind"], manifest["files"], finished=manifest["finished"])


def as_killed_mid_run(run: Path) -> None:
    """Leaves a finished policy run's manifest as a kill before the end leaves it: unfinished, its config."""
    write_manifest(run, "run", ["config.json"], finished=False)
