"""The SHOP2 stdout parser, on real SHOP2 2.11 printouts (tests/workstation/data/shop2-stdout).

The samples were produced by running the real SHOP2 under SBCL through the
workstation's own loader (see data/README.md); each test states what SHOP2
printed and what the parser must make of it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from workstation.errors import PlannerOutputError
from workstation.shop2_output import LispString, parse_planner_stdout, parse_shop2_output, read_forms, read_lisp

SAMPLES = Path(__file__).parent / "data" / "shop2-stdout"
FORKLIFT_PLAN = (
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
)


def sample(name: str) -> str:
    return (SAMPLES / name).read_text()


def test_forklift_plans_form_gives_the_papers_four_steps_and_statistics() -> None:
    out = parse_shop2_output(sample("forklift-plans.out"))
    assert out.domains == ("FORKLIFT",)
    assert out.problems == ("EXAMPLE",)
    (run,) = out.runs
    assert (run.problem, run.which, run.verbose) == ("EXAMPLE", "FIRST", "PLANS")
    assert run.totals is not None
    assert (run.totals.plans, run.totals.expansions, run.totals.inferences) == (1, 8, 15)
    assert run.totals.min_cost == run.totals.max_cost == 4.0
    assert run.plans[0].steps == FORKLIFT_PLAN
    assert run.plans[0].step_costs is None  # the short form prints no costs
    assert run.cost == 4.0  # taken from the Totals row


def test_the_plan_list_is_wrapped_over_two_lines_in_the_sample() -> None:
    text = sample("forklift-plans.out")
    plan_text = text.split("Plans:", 1)[1].strip()
    assert plan_text.count("\n") == 1  # SHOP2's pretty printer wrapped it
    assert parse_shop2_output(text).runs[0].plans[0].steps == FORKLIFT_PLAN


def test_long_plans_form_interleaves_costs_after_each_step() -> None:
    run = parse_shop2_output(sample("forklift-long-plans.out")).runs[0]
    assert run.verbose == "LONG-PLANS"
    assert run.plans[0].steps == FORKLIFT_PLAN
    assert run.plans[0].step_costs == (1.0, 1.0, 1.0, 1.0)
    assert run.cost == 4.0


@pytest.mark.parametrize("name", ["choices-all-plans.out", "choices-all-long-plans.out"])
def test_several_plans_in_both_forms(name: str) -> None:
    run = parse_shop2_output(sample(name)).runs[0]
    assert run.which == "ALL"
    assert [p.steps for p in run.plans] == [(("!GO", "ALPHA"),), (("!GO", "BETA"),), (("!GO", "GAMMA"),)]
    assert run.totals is not None and run.totals.plans == 3


def test_no_plan_is_a_normal_result_with_dashes_for_costs() -> None:
    run = parse_shop2_output(sample("choices-no-plan.out")).runs[0]
    assert not run.found
    assert run.plans == ()
    assert run.totals is not None
    assert (run.totals.plans, run.totals.min_cost, run.totals.max_cost) == (0, None, None)
    assert run.cost is None


def test_two_find_plans_calls_give_two_runs_found_by_name() -> None:
    out = parse_shop2_output(sample("two-problems.out"))
    assert [r.problem for r in out.runs] == ["THREE", "NONE"]
    assert out.run_for("three").plans[0].steps == (("!GO", "ALPHA"),)
    assert not out.run_for("NONE").found
    with pytest.raises(PlannerOutputError, match="expected SHOP2 output for problem MISSING"):
        out.run_for("missing")


def test_a_long_plan_wrapped_over_hundreds_of_lines_with_nested_arguments() -> None:
    run = parse_shop2_output(sample("blocks100-plans.out")).runs[0]
    assert len(run.plans[0].steps) == 619  # SHOP2's reference: 619 steps, cost 326
    assert run.cost == 326.0
    first = run.plans[0].steps[0]
    assert first[0] == "!ASSERT" and isinstance(first[1], tuple)  # nested goal list kept as data


def test_our_planners_bare_list_is_accepted() -> None:
    run = parse_planner_stdout("(((!MOVE ROBOT1 NODE1 NODE6) 1.0 (!PICKUP ROBOT1 BLOCK1) 1.0))\n")
    assert run.plans[0].steps == FORKLIFT_PLAN[:2]
    assert run.cost == 2.0
    assert not parse_planner_stdout("NIL\n").found


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "no output"),
        ("hello world\n", "expected only a list of plans.*found more"),
        ("hello\n", "expected a list of plans"),
        ("Plans:\n(((!MOVE A B) 1.0 (oops\n", "expected \\) to close this list"),
        ("Plans:\n42\n", "expected a list of plans"),
        ("Plans:\n(FOO)\n", "expected plan 1 to be a list of steps"),
        ("Plans:\n((FOO))\n", "expected a step such as .* found 'FOO'"),
        ("Plans:\n(((!A) 1.0 (!B)))\n", "expected a cost after every step"),
        ("Plans:\n(((!A) x))\n", "found 'x'"),
        ("(((!A)))\ntrailing junk\n", "found more"),
    ],
)
def test_garbage_is_reported_with_what_was_expected(text: str, message: str) -> None:
    with pytest.raises(PlannerOutputError, match=message):
        parse_planner_stdout(text)


def test_totals_that_disagree_with_the_list_are_refused() -> None:
    text = sample("forklift-plans.out").replace("           1     4.0", "           2     4.0")
    with pytest.raises(PlannerOutputError, match="expected 2 plans"):
        parse_shop2_output(text)


def test_a_broken_totals_row_is_refused() -> None:
    text = sample("forklift-plans.out").replace("15     0.", "fifteen 0.")
    with pytest.raises(PlannerOutputError, match="Totals row"):
        parse_shop2_output(text)


def test_numbers_come_back_as_clamr_can_carry_them_and_symbols_as_printed() -> None:
    run = parse_planner_stdout("(((!SET A 4.0200005 3/4 2 NIL \"s\") 1.5))\n")
    (step,) = run.plans[0].steps
    assert step == ("!SET", "A", 4.0200005, 0.75, 2, "NIL", LispString("s"))
    assert [type(v) for v in step[2:]] == [float, float, int, str, LispString]  # no SingleFloat, no Fraction
    assert run.cost == 1.5
    assert read_lisp("x (!Move r1)", 1) == (("!Move", "r1"), 12)


def test_syntax_errors_are_planner_output_errors_with_the_line_and_column_of_the_whole_text() -> None:
    text = "Defining domain D...\nPlans:\n(((!A) 1.0\n   (!B\n"
    with pytest.raises(PlannerOutputError, match=r"planner stdout:4:4: .*expected \) to close this list"):
        parse_shop2_output(text)
    with pytest.raises(PlannerOutputError, match="dotted list"):
        parse_planner_stdout("(((!A . B)))")


def test_read_forms_reads_every_form_of_a_file_as_written() -> None:
    assert read_forms("; plan\n(!go alpha) (!go Beta)\n; end\n") == [("!go", "alpha"), ("!go", "Beta")]
    assert read_forms("  ") == []
    with pytest.raises(PlannerOutputError, match="f.lisp:1:5: unterminated string"):
        read_forms('(a) "b', "f.lisp")
