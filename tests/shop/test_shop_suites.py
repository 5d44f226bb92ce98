"""Every problem of SHOP2's example suites: our first plan is SHOP2's, and validates.

SHOP2's recorded first plans (with internal ``!!`` operators) are in
``data/reference``; the example files themselves are read, unchanged, from the
SHOP2 distribution (see ``tests/shared_dirs.py``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import pytest
from shop_suites import SKIP_REASON, Case, available, cases

import shop
from shop.loader import Library, load_source

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not available(), reason=SKIP_REASON)]

# UMT2.lisp calls an operator !!DO-NOTHING that it never defines (SHOP2 only
# notices if planning reaches that branch); our strict check reports it, so
# this suite is read the way SHOP2 reads it.
LENIENT = {"UMT2"}


def _test_compare(x1: Any, x2: Any) -> Any:
    """Python version of the comparison that toy/sort-example.lisp defines in Lisp."""
    (q1,), v1 = x1.items, x1.tail
    (q2,), v2 = x2.items, x2.tail
    if q1 == "PREFERRED":
        return "T" if q2 == "UNPREFERRED" or v1 > v2 else ()
    if q2 == "PREFERRED":
        return ()
    return "T" if v1 > v2 else ()


@functools.cache
def _library(domain_file: Path, problem_file: Path, strict: bool) -> Library:
    lib = Library()
    load_source(domain_file, lib, check=strict)
    if problem_file != domain_file:
        load_source(problem_file, lib, check=strict)
    for dom in lib.domains.values():
        if "TEST-COMPARE" in lib.defuns:
            dom.register_function("TEST-COMPARE", _test_compare)
    return lib


def _load(case: Case) -> tuple[shop.Domain, shop.Problem]:
    lib = _library(case.domain_file, case.problem_file, case.suite not in LENIENT)
    prob = lib.problems[case.problem]
    name = prob.domain_name if prob.domain_name in lib.domains else lib.last_domain
    assert name is not None
    return lib.domains[name], prob


ALL = cases()


def test_every_suite_is_covered() -> None:
    suites = {c.suite for c in ALL}
    assert suites == {"blocks", "logistic", "depots", "UMT2", "toy", "IPC-Depots-SimpleTime", "IPC-Depots-Time"}
    assert len(ALL) >= 200


@pytest.mark.parametrize("case", ALL, ids=[c.id for c in ALL])
def test_first_plan_is_shop2s(case: Case) -> None:
    dom, prob = _load(case)
    if case.status == "error":
        with pytest.raises(shop.ShopError) as info:
            shop.find_plans(dom, prob, plan_tree=False)
        assert ("arity" in str(info.value)) or ("unbound variable" in str(info.value))
        return
    result = shop.find_plans(dom, prob, plan_tree=False)
    if case.status == "noplan":
        assert result.plans == []
        return
    assert result.plans, "SHOP2 finds a plan, we found none"
    plan = result.plans[0]
    assert [shop.format_term(s) for s in plan.full_steps] == case.reference_full_plan()
    assert len(plan.steps) == case.steps
    assert plan.cost == pytest.approx(case.cost, rel=1e-6)
    shop.validate_plan(dom, prob, plan.full_steps)


def test_umt2_latent_undefined_operator_is_reported_when_strict() -> None:
    case = next(c for c in ALL if c.suite == "UMT2")
    with pytest.raises(shop.ShopDomainError) as info:
        shop.read_domain(case.domain_file)
    assert "!!DO-NOTHING" in str(info.value) and info.value.line is not None
