"""Files written whole, and directories written by one process at a time.

Every file cfpred writes goes through :func:`atomic_path`: it is written to a temporary sibling and moved
onto its name only once complete, so a reader (or a resumed run after a kill) sees the old file or the new
one, never a part. Every command that writes a directory holds :func:`directory_lock` on it, so that a
second process on the same output is refused at once with the holder's name, instead of both failing.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import hashlib
import json
import os
import socket
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary sibling of ``path`` to write to, moved onto ``path`` when the block ends without error and
    removed when it raises. The temporary name keeps the suffix, for writers that read the format from it."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` whole."""
    with atomic_path(path) as temporary:
        temporary.write_bytes(data)


def write_json(path: Path, value: Any) -> None:
    """Writes ``value`` as indented JSON to ``path`` whole."""
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(value, indent=2))


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Writes ``rows`` (their keys the header) to ``path`` whole; nothing when there are no rows."""
    if not rows:
        return
    with atomic_path(path) as temporary, open(temporary, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


SEAL_MARK = b"\ncfpred-sha256:"
"""What separates a sealed file's bytes from their digest (:func:`write_sealed`)."""


def write_sealed(path: Path, data: bytes) -> None:
    """Writes ``data`` followed by its SHA-256 digest to ``path`` whole: one file that checks itself, for
    a file rewritten in place (a checkpoint), where a digest kept in a second file could not be updated in
    the same step."""
    write_bytes(path, data + SEAL_MARK + hashlib.sha256(data).hexdigest().encode())


def read_sealed(path: Path, error: type[Exception]) -> bytes:
    """The bytes :func:`write_sealed` wrote to ``path``, checked against their digest.

    Raises:
        error: the file lacks its digest or does not match it (damaged, edited or of an older cfpred).
    """
    sealed = Path(path).read_bytes()
    data, mark, digest = sealed.rpartition(SEAL_MARK)
    if not mark or hashlib.sha256(data).hexdigest().encode() != digest:
        raise error(
            f"{path} does not match the digest sealed into it when it was written: the file is damaged, edited "
            "or of an older cfpred; remove it to start again"
        )
    return data


def read_versioned_json(path: Path, format_version: int, error: type[Exception]) -> dict[str, Any]:
    """The JSON object in ``path``, checked to be of ``format_version``.

    Raises:
        error: ``path`` is not valid JSON or has another ``format_version`` (the caller's error type, so that
            each kind of file keeps its own).
    """
    try:
        value = json.loads(Path(path).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as problem:
        raise error(f"{path} is not valid JSON: {problem}") from problem
    found = value.get("format_version") if isinstance(value, dict) else None
    if found != format_version:
        raise error(f"{path} has format_version {found!r}, this cfpred reads {format_version}")
    return value


def sha256_of(path: Path) -> str:
    """The SHA-256 digest of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_digest(path: Path, expected: Any, error: type[Exception]) -> None:
    """Checks that ``path``'s bytes have the SHA-256 digest ``expected``, recorded when it was written.

    Raises:
        error: the digest differs (the file was damaged or replaced) or none was recorded.
    """
    if not isinstance(expected, str):
        raise error(f"no digest of {path} was recorded with it: write it again with this cfpred")
    if sha256_of(path) != expected:
        raise error(
            f"{path} does not match the digest recorded when it was written: the file is damaged or was replaced"
        )


class DirectoryLockedError(RuntimeError):
    """Another process is writing the directory."""


def _lock_file(directory: Path) -> Path:
    """The lock of ``directory``: a sibling, so that it exists before the directory does and outlives a rename.
    Named after the resolved path, so that a symlink or another spelling of the directory meets the same lock."""
    directory = Path(directory).resolve()
    return directory.with_name(f".{directory.name}.lock")


@contextlib.contextmanager
def directory_lock(directory: Path) -> Iterator[None]:
    """Holds an exclusive lock on ``directory`` for the block (an ``flock``: released however the process ends).

    Raises:
        DirectoryLockedError: another process holds it; the message names that process.
    """
    path = _lock_file(directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle: IO[str] = open(path, "a+")  # noqa: SIM115 (held for the block)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise DirectoryLockedError(
                f"{directory} is being written by {holder}; wait for it to end or use another output directory"
            ) from None
        handle.seek(0)
        handle.truncate()
        started = time.strftime("%Y-%m-%d %H:%M:%S")
        handle.write(f"process {os.getpid()} on {socket.gethostname()} ({' '.join(sys.argv)}, since {started})")
        handle.flush()
        yield
    finally:
        handle.close()
