"""Builds the package; compiles the planner's core with mypyc when it can.

Everything else about the package is in pyproject.toml.  The core modules
(``shop.native.CORE``) are compiled from their own source, so the compiled
planner and the pure-Python one are one program; ``shop/native.py`` decides
at import which one a process loads (see docs/shop.md, "The compiled core").
Where mypyc or a C compiler is missing, or ``SHOP_PURE_PYTHON`` is set, the
install still succeeds, pure Python, and says why.
"""

from __future__ import annotations

import json
import os
import runpy
import sys
from pathlib import Path
from typing import Any

from setuptools import setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
NATIVE: dict[str, Any] = runpy.run_path(str(HERE / "shop" / "native.py"))   # standard library only


def _say(message: str) -> None:
    print(f"setup.py: {message}", file=sys.stderr)


def core_extensions() -> list[Any]:
    """mypyc's extensions for the core modules, or [] (pure Python) with the reason said."""
    if os.environ.get(NATIVE["PURE_ENV"], "") not in ("", "0"):
        _say(f"{NATIVE['PURE_ENV']} is set: the planner's core stays pure Python")
        return []
    try:
        from mypyc.build import mypycify
    except ImportError as e:
        _say(f"mypyc is not available ({e}): the planner's core stays pure Python")
        return []
    paths = [name.replace(".", "/") + ".py" for name in NATIVE["CORE"]]
    try:
        return list(mypycify(paths, opt_level="3", group_name=NATIVE["GROUP"]))
    except (Exception, SystemExit) as e:  # mypyc refusing the source (it exits) must not fail the install
        _say(f"mypyc could not compile the core ({type(e).__name__}: {e}): it stays pure Python")
        return []


class CoreBuildExt(build_ext):
    """build_ext that records the compiled sources' hashes, and falls back to pure Python on failure."""

    def run(self) -> None:
        if not self.extensions:
            return
        try:
            super().run()
        except Exception as e:  # no compiler, no Python headers, a compile error: pure Python instead
            _say(f"compiling the core failed ({type(e).__name__}: {e}): it stays pure Python")
            self._remove_built()
            return
        record = json.dumps({"sources": NATIVE["source_hashes"](HERE / "shop")}, indent=1, sort_keys=True)
        folders = {Path(self.build_lib) / "shop"}
        if self.inplace:
            folders.add(HERE / "shop")
        for folder in folders:
            if folder.is_dir():
                (folder / NATIVE["BUILD_RECORD"]).write_text(record + "\n", encoding="utf-8")

    def _remove_built(self) -> None:
        """Leave no half of a build behind: shop/native.py would refuse it anyway, but say nothing stale."""
        for ext in self.extensions:
            path = Path(self.get_ext_fullpath(ext.name))
            path.unlink(missing_ok=True)


setup(ext_modules=core_extensions(), cmdclass={"build_ext": CoreBuildExt})
