"""Package-level checks: the documented examples run, the public names exist, no imports of ours."""

from __future__ import annotations

import doctest
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import clamr

ROOT = Path(__file__).resolve().parents[2]
#: The modules whose docstrings carry examples (the others have none to run).
MODULES_WITH_EXAMPLES = ["values", "model", "codec", "constructors", "connection"]


@pytest.mark.parametrize("name", MODULES_WITH_EXAMPLES)
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(f"clamr.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    # A module whose examples were deleted would "pass" with nothing run.
    assert result.attempted >= 1, f"expected examples in clamr.{name}'s docstrings, found none"
    assert result.failed == 0


def test_public_names_are_exported() -> None:
    for name in clamr.__all__:
        assert hasattr(clamr, name), name
    assert len(set(clamr.__all__)) == len(clamr.__all__)


def test_clamr_imports_nothing_else_of_ours_and_no_hypothesis() -> None:
    code = (
        "import sys, clamr, clamr.aio, clamr.cli, clamr.pretty;"
        "ours = {'shop', 'workstation', 'robot', 'warehouse_maps'};"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ours | {'hypothesis'});"
        "print(bad)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60, check=True)
    assert out.stdout.strip() == "[]"
