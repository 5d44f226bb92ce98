"""Where the SHOP2 example suites live and which file defines which problem.

The example files are read from the SHOP2 distribution that
``tests/shared_dirs.py`` finds (``SHOP2_HOME``, ``SHOP2_THIRD_PARTY`` or
``../shared/third_party``); SHOP2's recorded first plans were copied into
``data/reference`` (facts about SHOP2's output).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from shared_dirs import EXAMPLES, IPC, THIRD_PARTY, missing

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "data" / "reference"
DEPOTS = IPC / "Depots"
__all__ = ["Case", "cases", "available", "SKIP_REASON", "EXAMPLES", "THIRD_PARTY", "SUITES"]


@dataclass(frozen=True)
class Case:
    suite: str
    label: str          # the problem's name in the reference CSV
    domain_file: Path
    problem_file: Path
    problem: str        # the problem's name in the file (upper case)
    status: str         # ok | noplan | error
    steps: int
    cost: float
    shop2_seconds: float | None

    @property
    def id(self) -> str:
        return f"{self.suite}/{self.label}"

    def reference_full_plan(self) -> list[str]:
        path = REFERENCE / self.suite / f"{self.label}.fullplan"
        if not path.exists():
            return []
        return [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]


def _files(suite: str, label: str) -> tuple[Path, Path, str]:
    if suite == "blocks":
        n = label.split("_")[2]
        return EXAMPLES / "blocks" / "block2.lisp", EXAMPLES / "blocks" / f"problem{n}.lisp", label.upper()
    if suite == "logistic":
        n = label.split("-")[2]
        return (EXAMPLES / "logistic" / "logistic.lisp",
                EXAMPLES / "logistic" / f"Log_ran_problems_{n}.lisp", label.upper())
    if suite == "depots":
        return EXAMPLES / "depots" / "depots.lisp", EXAMPLES / "depots" / f"{label}.lisp", label.upper()
    if suite == "UMT2":
        f = label.split(".", 1)[1]
        return EXAMPLES / "UMT2" / "UMT2.lisp", EXAMPLES / "UMT2" / f"{f}.lisp", label.upper()
    if suite == "toy":
        f, name = label.split(".", 1)
        path = EXAMPLES / "toy" / f"{f}.lisp"
        return path, path, name.upper()
    if suite.startswith("IPC-Depots-"):
        kind = suite.split("-")[2]
        level, f = label.split("-", 1)
        dom = DEPOTS / kind / ("stdepots.lisp" if kind == "SimpleTime" else "tdepots.lisp")
        return dom, DEPOTS / kind / f"{level}_probs" / f"{f}.lisp", f.upper()
    raise KeyError(suite)


SUITES = ("blocks", "logistic", "depots", "UMT2", "toy", "IPC-Depots-SimpleTime", "IPC-Depots-Time")


def cases(suites: tuple[str, ...] = SUITES) -> list[Case]:
    out = []
    for suite in suites:
        with open(REFERENCE / f"{suite}.csv", newline="") as fh:
            for row in csv.DictReader(fh):
                dom, prob, name = _files(suite, row["problem"])
                secs = float(row["cold_s"]) if row["cold_s"] else None
                out.append(Case(suite, row["problem"], dom, prob, name, row["status"],
                                int(row["steps"] or 0), float(row["cost"] or 0), secs))
    return out


def available() -> bool:
    return EXAMPLES.is_dir()


SKIP_REASON = missing("SHOP2's example suites", EXAMPLES)
