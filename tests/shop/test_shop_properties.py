"""Property tests: random blocks-world and logistics problems in the suites' own
formats.  Every plan we find must validate; where SBCL is installed, a few are
also compared with the real SHOP2's first plan."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shared_dirs import ORACLE, needs_oracle
from shop_suites import EXAMPLES, SKIP_REASON, available

import shop

pytestmark = pytest.mark.skipif(not available(), reason=SKIP_REASON)

BLOCKS = EXAMPLES / "blocks" / "block2.lisp"
LOGISTICS = EXAMPLES / "logistic" / "logistic.lisp"


@functools.cache
def _domain(path: Path) -> shop.Domain:
    return shop.read_domain(path)


@st.composite
def towers(draw: st.DrawFn, names: list[str]) -> list[list[str]]:
    order = draw(st.permutations(names))
    cuts = sorted(draw(st.sets(st.integers(1, max(1, len(order) - 1)), max_size=len(order) - 1)))
    out, start = [], 0
    for c in cuts + [len(order)]:
        if order[start:c]:
            out.append(list(order[start:c]))
        start = c
    return out


def _tower_facts(ts: list[list[str]]) -> list[str]:
    facts = []
    for t in ts:
        facts.append(f"(on-table {t[0]})")
        facts += [f"(on {a} {b})" for b, a in zip(t, t[1:])]
        facts.append(f"(clear {t[-1]})")
    return facts


@st.composite
def blocks_problems(draw: st.DrawFn) -> str:
    n = draw(st.integers(2, 7))
    names = [f"b{i}" for i in range(1, n + 1)]
    init = draw(towers(names))
    goal = draw(towers(names))
    state = ["(arm-empty)"] + [f"(block {b})" for b in names] + _tower_facts(init)
    return (f"(make-problem 'rand-bw 'blocks-normal\n  '({' '.join(state)})\n"
            f"  '((achieve-goals ({' '.join(_tower_facts(goal))}))))")


@st.composite
def logistics_problems(draw: st.DrawFn) -> str:
    ncity = draw(st.integers(1, 3))
    facts: list[str] = []
    locs: list[str] = []
    airports: list[str] = []
    for c in range(1, ncity + 1):
        nloc = draw(st.integers(1, 3))
        facts += [f"(CITY city{c})", f"(AIRPORT LOC{c}-1)", f"(TRUCK truck{c}-1 city{c})",
                  f"(truck-at truck{c}-1 LOC{c}-{draw(st.integers(1, nloc))})"]
        airports.append(f"LOC{c}-1")
        for k in range(1, nloc + 1):
            facts += [f"(LOCATION LOC{c}-{k})", f"(IN-CITY LOC{c}-{k} city{c})"]
            locs.append(f"LOC{c}-{k}")
    for a in range(1, draw(st.integers(1, 2)) + 1):
        facts = [f"(AIRPLANE plane{a})", f"(airplane-at plane{a} {draw(st.sampled_from(airports))})"] + facts
    npkg = draw(st.integers(1, 4))
    tasks = []
    for p in range(1, npkg + 1):
        facts.append(f"(obj-at package{p} {draw(st.sampled_from(locs))})")
        tasks.append(f"(:task obj-at package{p} {draw(st.sampled_from(locs))})")
    return (f"(defproblem rand-log logistics\n ({' '.join(facts)})\n"
            f" (:unordered {' '.join(tasks)}))")


def _plan_and_validate(domain: shop.Domain, text: str) -> shop.Plan | None:
    (prob,) = shop.read_problems(text).values()
    result = shop.find_plans(domain, prob, plan_tree=False, time_limit_s=60)
    assert not result.timed_out
    if not result.plans:
        return None
    plan = result.plans[0]
    shop.validate_plan(domain, prob, plan.full_steps)
    return plan


@settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(blocks_problems())
def test_random_blocks_world_plans_validate_and_reach_the_goal(text: str) -> None:
    plan = _plan_and_validate(_domain(BLOCKS), text)
    assert plan is not None  # the Gupta-Nau algorithm always solves blocks world


@settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(logistics_problems())
def test_random_logistics_plans_validate(text: str) -> None:
    plan = _plan_and_validate(_domain(LOGISTICS), text)
    assert plan is not None


def _oracle(domain_file: Path, text: str, name: str, tmp: Path) -> list[str] | None:
    prob = tmp / "p.lisp"
    prob.write_text(text)
    proc = subprocess.run([str(ORACLE), "--full", "--timeout", "60", str(domain_file), str(prob), name],
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == 1:
        return None
    assert proc.returncode == 0, proc.stderr[-300:]
    return proc.stdout.splitlines()


@pytest.mark.sbcl
@needs_oracle
@settings(max_examples=3, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(text=blocks_problems())
def test_random_blocks_world_first_plan_is_shop2s(text: str, tmp_path: Path) -> None:
    plan = _plan_and_validate(_domain(BLOCKS), text)
    ours = [shop.format_term(s) for s in plan.full_steps] if plan is not None else None
    assert ours == _oracle(BLOCKS, text, "RAND-BW", tmp_path)


@pytest.mark.sbcl
@needs_oracle
@settings(max_examples=3, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(text=logistics_problems())
def test_random_logistics_first_plan_is_shop2s(text: str, tmp_path: Path) -> None:
    plan = _plan_and_validate(_domain(LOGISTICS), text)
    ours = [shop.format_term(s) for s in plan.full_steps] if plan is not None else None
    assert ours == _oracle(LOGISTICS, text, "RAND-LOG", tmp_path)
