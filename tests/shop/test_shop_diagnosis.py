"""The diagnosis names the cause of "no plan" on problems whose cause is known.

Each failing problem has a twin that differs only in the cause and has a
plan, so a diagnosis that names the cause names what really decides.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest
from shop_suites import SKIP_REASON, Case, available, cases

import shop
from shop.explain import Diagnosis
from shop.loader import Library, load_source
from shop.observe import find_plans_observed
from shop.trace import TRACE_KINDS, Tracer
from warehouse_maps.loader import load_map

DATA = Path(__file__).parent / "data" / "diagnosis"
FORKLIFT = shop.domain_path("forklift")
FIG7_FACTS = ["(free node11)", "(blockloc block1 node6)", "(holding robot1 nothing)", "(at robot1 node1)"]


def _problem(facts: list[str], task: str = "(unload robot1 block1 node11)", domain: str = "forklift") -> str:
    return f"(defproblem example {domain}\n  ({' '.join(facts)})\n  ({task}))\n"


def _diagnose(domain: shop.Domain, problem_text: str, **options: object) -> Diagnosis:
    problem = next(iter(shop.read_problems(problem_text).values()))
    assert shop.find_plans(domain, problem, **options).plans == []  # type: ignore[arg-type]
    result = find_plans_observed(domain, problem, **options)  # type: ignore[arg-type]
    assert result.plans == [] and result.diagnosis is not None
    return result.diagnosis


def _outcome(d: Diagnosis, branch: str | None) -> shop.diagnosis.BranchOutcome:
    return next(o for o in d.failures[0].outcomes if o.branch == branch)


def test_fig7_without_blockloc_names_the_blockloc_precondition_of_unload() -> None:
    domain = shop.read_domain(FORKLIFT)
    facts = [f for f in FIG7_FACTS if "blockloc" not in f]
    d = _diagnose(domain, _problem(facts))
    assert d.reason == "no-plan" and d.depth == 0
    assert d.failed_task == "(UNLOAD ROBOT1 BLOCK1 NODE11)"
    assert [(o.method, o.branch, o.outcome) for o in d.failures[0].outcomes] == [
        ("UNLOAD", "ALREADY-THERE", "fails"), ("UNLOAD", "GO-THERE-FIRST", "fails")]
    for o in d.failures[0].outcomes:
        assert o.failure is not None
        assert o.failure.literal == "(BLOCKLOC ?BLOCK ?N)"
        assert o.failure.instance == "(BLOCKLOC BLOCK1 ?N)"
        assert o.failure.bindings == {"?BLOCK": "BLOCK1"}
    assert "UNLOAD/ALREADY-THERE needs (BLOCKLOC BLOCK1 ?N) [?BLOCK=BLOCK1]" in d.short()


def test_a_missing_fact_is_named_with_its_near_misses() -> None:
    # the block is at node6 in the robot's belief, but the state says block2 is there
    domain = shop.read_domain(FORKLIFT)
    facts = ["(free node11)", "(blockloc block2 node6)", "(holding robot1 nothing)", "(at robot1 node1)"]
    d = _diagnose(domain, _problem(facts))
    failure = _outcome(d, "GO-THERE-FIRST").failure
    assert failure is not None and failure.instance == "(BLOCKLOC BLOCK1 ?N)"
    assert failure.reason == "no such fact in the state"
    assert failure.similar == ["(BLOCKLOC BLOCK2 NODE6)"]
    assert "(BLOCKLOC BLOCK1 ?N)" in d.format()


def test_an_operator_whose_precondition_fails_is_named_with_the_path_to_it() -> None:
    # the robot already holds something: it drives to the block, then cannot pick it up
    domain = shop.read_domain(FORKLIFT)
    facts = [f.replace("robot1 nothing", "robot1 block2") for f in FIG7_FACTS]
    assert shop.find_plans(domain, next(iter(shop.read_problems(_problem(FIG7_FACTS)).values()))).plans
    d = _diagnose(domain, _problem(facts))
    assert d.failed_task == "(!PICKUP ROBOT1 BLOCK1)" and d.failures[0].kind == "operator"
    op = d.failures[0].outcomes[0]
    assert op.method == "!PICKUP" and op.outcome == "fails" and op.failure is not None
    assert op.failure.instance == "(HOLDING ROBOT1 NOTHING)"
    assert op.failure.similar == ["(HOLDING ROBOT1 BLOCK2)"]
    assert d.steps == ["(!MOVE ROBOT1 NODE1 NODE6)"] and d.steps_total == 1
    assert [(p.method, p.branch, p.step) for p in d.path] == [
        ("UNLOAD", "GO-THERE-FIRST", None), ("GOTO", "GOTO0--", None), (None, None, "(!MOVE ROBOT1 NODE1 NODE6)")]
    assert d.network[0] == "(!PICKUP ROBOT1 BLOCK1)" and len(d.network) == 3


def test_a_wrong_branch_order_shows_the_branch_never_tried() -> None:
    path = DATA / "branch-order.lisp"
    domain, problems = shop.read_file(path)
    problem = problems["LOCKED-DOOR"]
    result = find_plans_observed(domain, problem)
    d = result.diagnosis
    assert result.plans == [] and d is not None
    assert d.failed_task == "(!OPEN FRONT)"
    failure = d.failures[0].outcomes[0].failure
    assert failure is not None and failure.instance == "(CLOSED FRONT)"
    assert len(d.path) == 1 and d.path[0].branch == "JUST-OPEN" and d.path[0].untried == ["UNLOCK-FIRST"]
    assert "(so UNLOCK-FIRST never tried)" in d.format()
    # the cause really is the order: the same branches swapped find a plan
    text = path.read_text()
    first = "    just-open\n    ((door ?door))\n    ((!open ?door) (!walk-through ?door))\n"
    second = ("    unlock-first\n    ((door ?door) (locked ?door))\n"
              "    ((!unlock ?door) (!open ?door) (!walk-through ?door))")
    assert first + second in text
    swapped = text.replace(first + second, second + "\n" + first.rstrip())
    domain2, problems2 = shop.read_file(swapped)
    assert shop.find_plans(domain2, problems2["LOCKED-DOOR"]).plans


def _route_problem(drop: tuple[str, str] | None) -> str:
    facts = [f for f in FIG7_FACTS]
    for track in load_map("forklift").tracks:
        if drop is not None and {track.a, track.b} == set(drop):
            continue
        facts += [f"(track {track.a} {track.b})", f"(track {track.b} {track.a})"]
    return _problem(facts, domain="forklift-routes")


def test_an_unreachable_node_on_the_forklift_map_is_the_task_every_dead_end_fails() -> None:
    domain = shop.read_domain(DATA / "forklift-routes.lisp")
    reachable = next(iter(shop.read_problems(_route_problem(None)).values()))
    assert shop.find_plans(domain, reachable).plans
    # node11 hangs off node10 alone: without that track nothing leads there
    d = _diagnose(domain, _route_problem(("node10", "node11")))
    assert d.failed_task == "(GOTO ROBOT1 NODE11)"
    # nearly every dead end is a way towards node11 that ends nowhere (the rest are
    # detours on the way to the block)
    assert d.failed_most[0][0] == "(GOTO ROBOT1 NODE11)" and d.failed_most[0][1] > 0.9 * d.dead_ends > 100
    arrived = _outcome(d, "ARRIVED").failure
    assert arrived is not None and arrived.instance == "(AT ROBOT1 NODE11)"
    assert d.network == ["(GOTO ROBOT1 NODE11)", "(!PUTDOWN ROBOT1 BLOCK1 NODE11)"]  # it had the block


def test_a_time_limit_says_where_the_search_was_and_what_it_expanded_most() -> None:
    domain, problems = shop.read_file(DATA / "endless.lisp")
    result = find_plans_observed(domain, problems["FOREVER"], time_limit_s=0.3)
    d = result.diagnosis
    assert result.timed_out and d is not None and d.reason == "time-limit"
    assert d.failures == [] and d.dead_ends == 0
    assert d.depth > 10 and d.network in (["(WANDER)"], ["(!STEP A B)", "(WANDER)"], ["(!STEP B A)", "(WANDER)"])
    names = [t for t, _ in d.expanded_most]
    assert names[:2] in (["WANDER", "!STEP"], ["!STEP", "WANDER"])
    assert "time limit" in d.format() and "WANDER" in d.short()


def test_a_diagnosis_is_bounded_in_size() -> None:
    # a long chain of failures: every list and term in the report is cut
    domain = shop.read_domain(DATA / "forklift-routes.lisp")
    d = _diagnose(domain, _route_problem(("node10", "node11")))
    doc = d.to_json()
    assert len(doc["path"]) <= 8 and len(doc["steps"]) <= 8 and len(doc["network"]) <= 8
    assert len(json.dumps(doc)) < 8000
    assert len(d.short(300)) <= 300
    long_task = "(unload robot1 " + "x" * 500 + " node11)"
    d2 = _diagnose(shop.read_domain(FORKLIFT), _problem(FIG7_FACTS, long_task))
    assert d2.failed_task is not None and len(d2.failed_task) <= 160 and d2.failed_task.endswith("...")


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shop", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture
def fig7_without_blockloc(tmp_path: Path) -> Path:
    path = tmp_path / "no-blockloc.lisp"
    path.write_text(_problem([f for f in FIG7_FACTS if "blockloc" not in f]))
    return path


def test_cli_explain_prints_the_diagnosis_and_exits_1(fig7_without_blockloc: Path) -> None:
    proc = _cli(str(FORKLIFT), str(fig7_without_blockloc), "--explain", "--format", "steps")
    assert proc.returncode == 1 and proc.stdout == ""
    assert "could not reduce (UNLOAD ROBOT1 BLOCK1 NODE11):" in proc.stderr
    assert "UNLOAD branch GO-THERE-FIRST: (BLOCKLOC BLOCK1 ?N)" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_explain_json_carries_the_diagnosis_as_data(fig7_without_blockloc: Path) -> None:
    proc = _cli(str(FORKLIFT), str(fig7_without_blockloc), "--explain", "--format", "json")
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert doc["plans"] == []
    failure = doc["diagnosis"]["failures"][0]
    assert failure["task"] == "(UNLOAD ROBOT1 BLOCK1 NODE11)"
    assert failure["outcomes"][0]["failure"]["literal"] == "(BLOCKLOC ?BLOCK ?N)"


def test_cli_without_explain_says_only_no_plan(fig7_without_blockloc: Path) -> None:
    proc = _cli(str(FORKLIFT), str(fig7_without_blockloc))
    assert proc.returncode == 1 and "BLOCKLOC" not in proc.stderr
    assert "diagnosis" not in _cli(str(FORKLIFT), str(fig7_without_blockloc), "--format", "json").stdout



def _small_cases() -> list[Case]:
    by_suite: dict[str, list[Case]] = {}
    for case in cases():
        if case.status != "error":
            by_suite.setdefault(case.suite, []).append(case)
    return [c for group in by_suite.values() for c in sorted(group, key=lambda c: c.steps)[:2]]


@pytest.mark.skipif(not available(), reason=SKIP_REASON)
@pytest.mark.parametrize("case", _small_cases(), ids=lambda c: c.id)
def test_the_watched_search_is_the_same_search(case: Case) -> None:
    # watching (and tracing) must not change a single choice: SHOP2's first plan, or its no-plan
    lib = Library()
    load_source(case.domain_file, lib, check=False)
    if case.problem_file != case.domain_file:
        load_source(case.problem_file, lib, check=False)
    problem = lib.problems[case.problem]
    name = problem.domain_name if problem.domain_name in lib.domains else lib.last_domain
    assert name is not None
    tracer = Tracer(frozenset(TRACE_KINDS), io.StringIO(), limit=50)
    result = find_plans_observed(lib.domains[name], problem, tracer=tracer)
    assert 0 < tracer.written <= 50
    if case.status == "noplan":
        assert result.plans == [] and result.diagnosis is not None and result.diagnosis.failures
        return
    assert [shop.format_term(s) for s in result.plans[0].full_steps] == case.reference_full_plan()
    assert result.diagnosis is None


def test_cli_explain_after_a_time_limit_says_what_was_expanded_most() -> None:
    path = DATA / "endless.lisp"
    proc = _cli(str(path), str(path), "--explain", "--time-limit", "0.3", "--format", "steps")
    assert proc.returncode == 1
    assert "no plan found for problem FOREVER (time limit reached)" in proc.stderr
    assert "the time limit stopped the search after" in proc.stderr
    assert "tasks expanded most: " in proc.stderr and "WANDER x" in proc.stderr
