"""The plans, expansions and inferences of a fixed set of problems, as JSON: run once per build of the core.

``python tests/shop/native_plans.py`` prints them for whichever build of the
planner's core the process loads (``SHOP_PURE_PYTHON=1``: the source), so
``test_shop_native.py`` can compare the compiled build with the pure-Python
one problem by problem.  The set: the paper's forklift problem, and where
SHOP2's example suites are beside the clone, problems of the blocks,
logistics and depots suites and the Lisp-heavy UM Translog one;
and the Lisp-domain cases asked of SHOP2 (EQUAL, protections, axiom memos).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import shop
from shop.loader import Library, load_source

HERE = Path(__file__).resolve().parent
# after shop is imported: tests/ holds a folder named shop too, which must not stand in for the package
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from shop_suites import EXAMPLES, available  # noqa: E402

# (suite folder, domain file, problem file, how many of its problems, from the first)
SUITE_CASES: tuple[tuple[str, str, str, int], ...] = (
    ("blocks", "block2.lisp", "problem100.lisp", 3),
    ("logistic", "logistic.lisp", "Log_ran_problems_15.lisp", 3),
    ("depots", "depots.lisp", "pfile3.lisp", 1),
    ("depots", "depots.lisp", "pfile5.lisp", 1),
    ("UMT2", "UMT2.lisp", "pfile1.lisp", 1),
)
LISP_DOMAINS = HERE / "data" / "lisp_domains"
# files of tests/shop/data/lisp_domains holding a domain and its problems (SHOP2's EQUAL, protections)
LISP_FILES = ("eql.lisp", "protect-order.lisp", "memo.lisp", "backtrack.lisp")


def _one(domain: shop.Domain, problem: shop.Problem, which: str = "first") -> dict[str, Any]:
    res = shop.find_plans(domain, problem, which=which)
    return {"plans": [[shop.format_step(s) for s in p.steps] for p in res.plans],
            "costs": [str(p.cost) for p in res.plans],
            "expansions": res.stats.expansions, "inferences": res.stats.inferences}


def results() -> dict[str, Any]:
    """Every case's plans and counts, by a name of the case."""
    out: dict[str, Any] = {"status": shop.native.status().compiled}
    forklift = Path(shop.__file__).parent / "domains"
    lib = Library()
    for f in sorted(forklift.glob("*.lisp")):
        load_source(f, lib, check=False)
    for name, problem in sorted(lib.problems.items()):
        dom = lib.domains.get(problem.domain_name) or lib.domains[lib.last_domain]
        out[f"domains/{name}"] = _one(dom, problem)
    for fname in LISP_FILES:
        lib = Library()
        load_source(LISP_DOMAINS / fname, lib, check=False)
        for name, problem in sorted(lib.problems.items()):
            dom = lib.domains.get(problem.domain_name) or lib.domains[lib.last_domain]
            out[f"lisp_domains/{fname}/{name}"] = _one(dom, problem)
    if available():
        for folder, dfile, pfile, count in SUITE_CASES:
            lib = Library()
            load_source(EXAMPLES / folder / dfile, lib, check=False)
            load_source(EXAMPLES / folder / pfile, lib, check=False)
            dom = lib.domains[lib.last_domain]
            for name in list(lib.problems)[:count]:
                out[f"{folder}/{name}"] = _one(dom, lib.problems[name])
        lib = Library()
        load_source(EXAMPLES / "blocks" / "block2.lisp", lib, check=False)
        load_source(EXAMPLES / "blocks" / "problem100.lisp", lib, check=False)
        dom = lib.domains[lib.last_domain]
        first = next(iter(lib.problems))
        out[f"blocks/{first}/all"] = _one(dom, lib.problems[first], which="all")
    return out


if __name__ == "__main__":
    json.dump(results(), sys.stdout, indent=0, sort_keys=True)
