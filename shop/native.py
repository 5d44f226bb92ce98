"""Which build of the planner's core this process runs: compiled by mypyc, or the Python source.

The modules in :data:`CORE` are the planner's hot paths.  ``setup.py``
compiles them with mypyc when it can (a C compiler and mypyc are there, and
``SHOP_PURE_PYTHON`` is not set at build time), from the very source files in
this package, and records a hash of each source beside them
(:data:`BUILD_RECORD`).  The compiled modules are the same program as the
source: nothing is written twice, and the pure-Python build is always there.

A compiled module is used only when every core source still hashes as it did
at the build.  After an edit (or a checkout) without a rebuild, or with
``SHOP_PURE_PYTHON=1`` in the environment, every core module is loaded from
its ``.py`` file instead: all or none, because compiled core modules call one
another directly, not through the import system.  Python would otherwise
prefer a stale extension module over the edited source beside it.

This module must stay pure Python and import only the standard library: it
runs from ``shop/__init__.py`` before any core module is imported.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType
from typing import NamedTuple

__all__ = ["CORE", "GROUP", "BUILD_RECORD", "PURE_ENV", "Status", "status", "source_hashes", "install"]

CORE: tuple[str, ...] = (
    "shop.eql",
    "shop.state",
    "shop.unify",
    "shop.template",
    "shop.tasknet",
    "shop.fastpath",
    "shop.operators",
    "shop.planner",
    "shop.compiled",
    "shop.prover",
)
"""The modules setup.py compiles, as import names (their sources are ``shop/<name>.py``).

The prover (``shop.prover``, ``shop.compiled``) recurses once per goal and per axiom it
expands, as deep as the facts lead it, and compiled code recurses on the C stack without
Python's recursion limit: it counts its own levels against the thread's stack and raises
``RecursionError`` before the stack runs out (``shop.stack``).  The other modules recurse
only along a term's or a task network's nesting."""

GROUP = "shop.core"
"""mypyc's name for the compiled group: its shared library is ``shop/core__mypyc`` (plus the platform's suffix)."""

BUILD_RECORD = "native_build.json"
"""The file (in this package's folder) where setup.py records the hashes of the sources it compiled."""

PURE_ENV = "SHOP_PURE_PYTHON"
"""Set to anything but "" or "0": build nothing (setup.py) or load nothing compiled (at import)."""

_HERE = Path(__file__).resolve().parent


class Status(NamedTuple):
    """What this process runs, and why."""

    compiled: bool
    """Whether the core modules are the compiled ones."""
    reason: str
    """Why, in words (printed by the benchmarks beside their figures)."""


def source_hashes(folder: Path = _HERE) -> dict[str, str]:
    """The SHA-256 of each core module's source in FOLDER (a missing file hashes as "")."""
    out: dict[str, str] = {}
    for name in CORE:
        path = folder / (name.rpartition(".")[2] + ".py")
        try:
            out[name] = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            out[name] = ""
    return out


def _extension(folder: Path, name: str) -> Path | None:
    """The compiled extension file of core module NAME in FOLDER, if there is one."""
    stem = name.rpartition(".")[2]
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / (stem + suffix)
        if path.is_file():
            return path
    return None


def _decide(folder: Path, environ: os._Environ[str] | dict[str, str]) -> Status:
    if environ.get(PURE_ENV, "") not in ("", "0"):
        return Status(False, f"pure Python: {PURE_ENV} is set")
    if all(_extension(folder, name) is None for name in CORE):
        return Status(False, "pure Python: the core was not compiled (see docs/shop.md, 'The compiled core')")
    try:
        record = json.loads((folder / BUILD_RECORD).read_text(encoding="utf-8"))
        hashes = record["sources"]
    except (OSError, ValueError, KeyError, TypeError):
        return Status(False, f"pure Python: compiled modules without a readable {BUILD_RECORD}")
    missing = [name for name in (*CORE, GROUP + "__mypyc") if _extension(folder, name) is None]
    if missing:
        return Status(False, f"pure Python: {', '.join(missing)} not compiled")
    current = source_hashes(folder)
    changed = [name for name in CORE if hashes.get(name) != current[name]]
    if changed:
        return Status(False, f"pure Python: {', '.join(changed)} changed since the build (reinstall to compile "
                             "again)")
    return Status(True, f"compiled by mypyc ({len(CORE)} core modules)")


def _strays(folder: Path) -> list[str]:
    """Modules of FOLDER with an extension file but no longer in CORE (left by an older build): never loaded."""
    core = {name.rpartition(".")[2] for name in CORE} | {GROUP.rpartition(".")[2] + "__mypyc"}
    out = []
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        for path in folder.glob("*" + suffix):
            stem = path.name[: -len(suffix)]
            if stem not in core and (folder / (stem + ".py")).is_file():
                out.append("shop." + stem)
    return out


class _SourceFirst:
    """A meta path finder that loads the modules NAMES from their ``.py`` files."""

    def __init__(self, folder: Path, names: set[str]) -> None:
        self.folder = folder
        self.names = names

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> ModuleSpec | None:
        if fullname not in self.names:
            return None
        source = self.folder / (fullname.rpartition(".")[2] + ".py")
        return importlib.util.spec_from_file_location(fullname, source)


_STATUS: Status | None = None


def install() -> Status:
    """Decide, once per process, which build of the core is loaded (before any core module is)."""
    global _STATUS
    if _STATUS is None:
        _STATUS = _decide(_HERE, os.environ)
        names = set(_strays(_HERE))
        if not _STATUS.compiled and any(_extension(_HERE, name) is not None for name in CORE):
            names.update(CORE)
        if names and not any(name in sys.modules for name in names):
            sys.meta_path.insert(0, _SourceFirst(_HERE, names))
    return _STATUS


def status() -> Status:
    """Which build of the core this process runs, and why."""
    return install()


if __name__ == "shop.native":   # imported by shop/__init__.py (setup.py reads this file without running it)
    install()
