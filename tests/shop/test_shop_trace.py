"""``--trace``: the search as it goes, by kind, bounded."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest

import shop
from shop.errors import ShopUsageError
from shop.observe import find_plans_observed
from shop.trace import Tracer, parse_kinds

DATA = Path(__file__).parent / "data" / "diagnosis"
FORKLIFT = shop.domain_path("forklift")
EXAMPLE = shop.domain_path("forklift-example")


def _trace(kinds: str, **options: object) -> list[str]:
    out = io.StringIO()
    domain = shop.read_domain(FORKLIFT)
    problem = shop.read_problems(EXAMPLE)["EXAMPLE"]
    result = find_plans_observed(domain, problem, explain=False,
                                 tracer=Tracer(parse_kinds(kinds), out, **options))  # type: ignore[arg-type]
    assert [shop.format_step(s) for s in result.plans[0].steps] == [
        "(!MOVE ROBOT1 NODE1 NODE6)", "(!PICKUP ROBOT1 BLOCK1)", "(!MOVE ROBOT1 NODE6 NODE11)",
        "(!PUTDOWN ROBOT1 BLOCK1 NODE11)"]
    return out.getvalue().splitlines()


def test_each_kind_traces_its_own_events() -> None:
    tasks = _trace("tasks")
    assert [line.split(None, 1)[1] for line in tasks] == [
        "task (UNLOAD ROBOT1 BLOCK1 NODE11)", "task (GOTO ROBOT1 NODE6)", "task (!MOVE ROBOT1 NODE1 NODE6)",
        "task (!PICKUP ROBOT1 BLOCK1)", "task (GOTO ROBOT1 NODE11)", "task (!MOVE ROBOT1 NODE6 NODE11)",
        "task (!PUTDOWN ROBOT1 BLOCK1 NODE11)"]
    methods = _trace("methods")
    # the first branch was tried and failed: the trace says on which literal
    assert "method UNLOAD branch ALREADY-THERE: (AT ROBOT1 NODE6): no such fact in the state" in methods[0]
    assert "method UNLOAD branch GO-THERE-FIRST reduces (UNLOAD ROBOT1 BLOCK1 NODE11)" in methods[1]
    assert all("method" in line for line in methods) and len(methods) == 4
    operators = _trace("operators")
    assert [line.split(None, 1)[1] for line in operators] == [
        "operator applied (!MOVE ROBOT1 NODE1 NODE6)", "operator applied (!PICKUP ROBOT1 BLOCK1)",
        "operator applied (!MOVE ROBOT1 NODE6 NODE11)", "operator applied (!PUTDOWN ROBOT1 BLOCK1 NODE11)"]
    assert sorted(_trace("all")) == sorted(tasks + methods + operators)
    assert _trace("tasks,operators") == [line for line in _trace("all") if "method" not in line]


def test_lines_are_indented_by_depth() -> None:
    depths = [int(line.split()[0]) for line in _trace("tasks")]
    assert depths == [0, 1, 2, 3, 4, 5, 6]
    assert _trace("tasks")[2].startswith("   2   task")


def test_the_trace_is_bounded_in_lines_and_width() -> None:
    lines = _trace("all", limit=5, width=40)
    assert len(lines) == 6 and all(len(line) <= 40 for line in lines[:5])
    assert lines[-1] == "trace: 10 more event(s) not shown (limit 5 lines)"


def test_a_failing_operator_is_traced_with_its_precondition() -> None:
    out = io.StringIO()
    domain = shop.read_domain(FORKLIFT)
    problem = next(iter(shop.read_problems(
        "(defproblem p forklift ((free node11) (blockloc block1 node6) (holding robot1 block2) (at robot1 node1))"
        " ((unload robot1 block1 node11)))").values()))
    find_plans_observed(domain, problem, explain=False, tracer=Tracer(frozenset({"operators"}), out))
    assert out.getvalue().splitlines()[-1].split(None, 1)[1] == (
        "operator (!PICKUP ROBOT1 BLOCK1) fails: !PICKUP: (HOLDING ROBOT1 NOTHING): no such fact in the state "
        "(with ?ROBOT=ROBOT1)")


def test_unknown_kinds_are_refused_saying_what_is_expected() -> None:
    with pytest.raises(ShopUsageError, match="expected a trace kind among tasks, methods, operators or all, "
                                              "found 'states'"):
        parse_kinds("tasks,states")


def test_cli_traces_on_stderr_and_keeps_stdout_the_plan() -> None:
    proc = subprocess.run([sys.executable, "-m", "shop", str(FORKLIFT), str(EXAMPLE), "--format", "steps",
                           "--trace", "operators"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert proc.stdout.splitlines()[0] == "(!MOVE ROBOT1 NODE1 NODE6)"
    assert proc.stderr.count("operator applied") == 4
    bad = subprocess.run([sys.executable, "-m", "shop", str(FORKLIFT), str(EXAMPLE), "--trace", "states"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "expected a trace kind" in bad.stderr and "Traceback" not in bad.stderr
