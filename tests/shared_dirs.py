"""Where the tests find what is not part of the project: SHOP2, its reference plans, the paper.

Looked up the way users point at SHOP2, in this order:

- ``SHOP2_HOME``: a SHOP2 2.11 source tree (what the workstation uses).  Its
  ``examples/`` are the example suites, and its parent folder is taken as the
  ``third_party`` folder that holds the oracle, the reference plans and the
  converted IPC problems beside it.
- ``SHOP2_THIRD_PARTY``: that ``third_party`` folder itself (its ``shop2/``
  is the tree when ``SHOP2_HOME`` is not set).
- Otherwise ``../shared/third_party`` beside the clone.

The paper's figures are in ``paper/`` beside the ``third_party`` folder.
Every skip names what is missing, where it was looked for and which
variable to set (:func:`missing`).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

__all__ = ["THIRD_PARTY", "SHOP2_HOME", "EXAMPLES", "REFERENCE_PLANS", "ORACLE", "IPC", "PAPER", "missing",
           "needs_oracle"]

REPO = Path(__file__).resolve().parents[1]


def _third_party() -> Path:
    if os.environ.get("SHOP2_THIRD_PARTY"):
        return Path(os.environ["SHOP2_THIRD_PARTY"])
    if os.environ.get("SHOP2_HOME"):
        return Path(os.environ["SHOP2_HOME"]).parent
    return REPO.parent / "shared" / "third_party"


THIRD_PARTY = _third_party()
SHOP2_HOME = Path(os.environ["SHOP2_HOME"]) if os.environ.get("SHOP2_HOME") else THIRD_PARTY / "shop2"
EXAMPLES = SHOP2_HOME / "examples"
REFERENCE_PLANS = THIRD_PARTY / "shop2-reference-plans"
ORACLE = THIRD_PARTY / "oracle" / "run-shop2.sh"
IPC = THIRD_PARTY / "ipc2002-converted"
PAPER = THIRD_PARTY.parent / "paper"

_HOW = ("set SHOP2_HOME to a SHOP2 2.11 tree whose parent folder holds the oracle and reference plans, "
        "or SHOP2_THIRD_PARTY to that folder")


def missing(what: str, path: Path) -> str:
    """A skip reason: what is missing, where it was looked for, and which variable to set."""
    if path == PAPER or PAPER in path.parents:
        how = f"the paper's figures are looked for in paper/ beside the third_party folder: {_HOW}"
    else:
        how = _HOW
    return f"{what} not found at {path} ({how})"


def _oracle_unavailable() -> str:
    if not ORACLE.exists():
        return missing("the SHOP2 oracle", ORACLE)
    if shutil.which("sbcl") is None:
        return "the SHOP2 oracle needs sbcl on PATH (apt-get install -y sbcl cl-iterate)"
    return ""


#: For tests that ask the real SHOP2 (``oracle/run-shop2.sh``) for its plan.
needs_oracle = pytest.mark.skipif(bool(_oracle_unavailable()), reason=_oracle_unavailable() or "the oracle runs")
