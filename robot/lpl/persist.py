"""Crash-safe storage of small JSON documents (the plan library's file).

A KoreBot II can lose power at any moment.  Writes go to a temporary file in
the same directory, are flushed and fsynced, then renamed over the old file
(``os.replace`` is atomic on POSIX), and the directory is fsynced so the
rename itself survives.  A reader therefore sees the old document or the new
one, never half of either.  Each document carries a SHA-256 of its body so
corruption from outside (a bad flash block, a hand edit) is detected too.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from ..errors import PlanLibraryError

__all__ = ["write_document", "read_document", "set_aside", "remove_stale_temporaries", "CorruptDocument"]


class CorruptDocument(PlanLibraryError):
    """The file exists but is not a sound document of the expected kind."""


def _digest(body: Any) -> str:
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(canonical.encode("ascii")).hexdigest()


def write_document(path: Path, kind: str, version: int, body: Any) -> None:
    """Atomically replace ``path`` with a checksummed document."""
    document = {"kind": kind, "version": version, "sha256": _digest(body), "body": body}
    data = json.dumps(document, sort_keys=True, indent=1).encode("utf-8")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_document(path: Path, kind: str, version: int, max_bytes: int | None = None) -> Any | None:
    """The body stored at ``path``; None when there is no file; CorruptDocument when unsound.

    ``max_bytes`` bounds what is read: a small robot must not load a file
    that would not fit its memory.
    """
    try:
        size = path.stat().st_size
        if max_bytes is not None and size > max_bytes:
            raise CorruptDocument(f"{path}: expected at most {max_bytes} bytes, found {size}")
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CorruptDocument(f"{path}: cannot read: {exc}") from exc
    try:
        document = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptDocument(f"{path}: expected a JSON document, found unreadable bytes ({exc})") from None
    if not isinstance(document, dict):
        raise CorruptDocument(f"{path}: expected a JSON object, found {type(document).__name__}")
    if document.get("kind") != kind:
        raise CorruptDocument(f"{path}: expected a {kind!r} document, found kind {document.get('kind')!r}")
    if document.get("version") != version:
        raise CorruptDocument(f"{path}: expected version {version}, found {document.get('version')!r}")
    body = document.get("body")
    if document.get("sha256") != _digest(body):
        raise CorruptDocument(f"{path}: checksum mismatch: the file was changed or damaged")
    return body


def set_aside(path: Path) -> Path:
    """Rename a corrupt file out of the way (kept for a person to inspect)."""
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    n = 1
    while target.exists():
        target = path.with_name(f"{path.name}.corrupt-{stamp}-{n}")
        n += 1
    os.replace(path, target)
    return target


def remove_stale_temporaries(path: Path) -> int:
    """Delete temporary files a killed writer left beside ``path``; returns how many."""
    removed = 0
    if not path.parent.is_dir():
        return 0
    for leftover in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            leftover.unlink()
            removed += 1
        except OSError:
            pass
    return removed
