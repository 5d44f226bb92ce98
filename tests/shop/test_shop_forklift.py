"""The paper's forklift problem gives exactly Fig. 8's plan, by library and CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from shared_dirs import EXAMPLES, missing

import shop
from shop.cli import main

FIG8 = (("!MOVE", "ROBOT1", "NODE1", "NODE6"), ("!PICKUP", "ROBOT1", "BLOCK1"),
        ("!MOVE", "ROBOT1", "NODE6", "NODE11"), ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"))
DOMAIN = shop.domain_path("forklift")
PROBLEM = shop.domain_path("forklift-example")


def test_library_gives_fig8() -> None:
    dom = shop.read_domain(DOMAIN)
    probs = shop.read_problems(PROBLEM)
    assert list(probs) == ["EXAMPLE"]
    result = shop.find_plans(dom, probs["EXAMPLE"])
    assert [p.steps for p in result.plans] == [FIG8]
    plan = result.plans[0]
    assert plan.cost == 4.0
    assert result.stats.expansions == 8 and result.stats.inferences > 0
    shop.validate_plan(dom, probs["EXAMPLE"], plan.steps)
    assert shop.format_plans_lisp(result.plans, width=None) == (
        "(((!MOVE ROBOT1 NODE1 NODE6) (!PICKUP ROBOT1 BLOCK1) (!MOVE ROBOT1 NODE6 NODE11) "
        "(!PUTDOWN ROBOT1 BLOCK1 NODE11)))")
    assert shop.format_plans_lisp(result.plans, with_costs=True).startswith(
        "(((!MOVE ROBOT1 NODE1 NODE6) 1.0 (!PICKUP ROBOT1 BLOCK1) 1.0")


def test_plan_tree_names_methods_and_branches() -> None:
    dom = shop.read_domain(DOMAIN)
    prob = shop.read_problems(PROBLEM)["EXAMPLE"]
    tree = shop.find_plans(dom, prob).plans[0].tree
    (root,) = tree
    assert root.task == ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")
    assert (root.method, root.branch) == ("UNLOAD", "GO-THERE-FIRST")
    goto = root.children[0]
    assert goto.method == "GOTO" and goto.children[0].step == FIG8[0]
    assert [c.step for c in root.children[1:]] == [FIG8[1], None, FIG8[3]]


def test_same_file_can_hold_domain_and_problem(tmp_path: Path) -> None:
    both = tmp_path / "both.lisp"
    both.write_text(DOMAIN.read_text() + "\n" + PROBLEM.read_text())
    dom, probs = shop.read_file(both)
    assert dom is not None and dom.name == "FORKLIFT"
    assert shop.find_plans(dom, probs["EXAMPLE"]).plans[0].steps == FIG8


def test_cli_steps(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(DOMAIN), str(PROBLEM), "example", "--format", "steps"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["(!MOVE ROBOT1 NODE1 NODE6)", "(!PICKUP ROBOT1 BLOCK1)",
                   "(!MOVE ROBOT1 NODE6 NODE11)", "(!PUTDOWN ROBOT1 BLOCK1 NODE11)"]


def test_cli_lisp_is_parsable_and_json_has_stats(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(DOMAIN), str(PROBLEM)]) == 0
    out = capsys.readouterr().out
    assert shop.parse_sexpr(out) == (FIG8,)
    assert main([str(DOMAIN), str(PROBLEM), "--format", "json", "--tree", "--stats"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["plans"][0]["steps"][0] == "(!MOVE ROBOT1 NODE1 NODE6)"
    assert doc["stats"]["expansions"] == 8
    assert doc["plans"][0]["tree"][0]["method"] == "UNLOAD"
    assert "expansions: 8" in captured.err


def test_cli_no_plan_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    prob = tmp_path / "p.lisp"
    prob.write_text("(defproblem stuck forklift ((at robot1 node1)) ((unload robot1 block1 node11)))")
    assert main([str(DOMAIN), str(prob), "--format", "steps"]) == 1
    assert "no plan" in capsys.readouterr().err


def test_cli_bad_input_exits_2_with_position(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.lisp"
    bad.write_text("(defdomain d (\n  (:operator (move ?a) () () ())))")
    assert main([str(bad), str(PROBLEM)]) == 2
    assert f"{bad}:2:14:" in capsys.readouterr().err
    assert main([str(DOMAIN), str(PROBLEM), "nosuch"]) == 2


def test_python_dash_m_shop() -> None:
    proc = subprocess.run([sys.executable, "-m", "shop", str(DOMAIN), str(PROBLEM), "--format", "steps"],
                          capture_output=True, text=True, timeout=60,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0
    assert proc.stdout.splitlines()[0] == "(!MOVE ROBOT1 NODE1 NODE6)"


PRINTOUTS = Path(__file__).resolve().parent / "data" / "printouts"


def test_cli_lisp_output_is_shop2s_printout_of_fig8(capsys: pytest.CaptureFixture[str]) -> None:
    # What SHOP2 2.11 prints after "Plans:" with :verbose :plans / :long-plans
    assert main([str(DOMAIN), str(PROBLEM)]) == 0
    assert capsys.readouterr().out == (
        "(((!MOVE ROBOT1 NODE1 NODE6) (!PICKUP ROBOT1 BLOCK1)\n"
        "  (!MOVE ROBOT1 NODE6 NODE11) (!PUTDOWN ROBOT1 BLOCK1 NODE11)))\n")
    assert main([str(DOMAIN), str(PROBLEM), "--with-costs"]) == 0
    assert capsys.readouterr().out == (
        "(((!MOVE ROBOT1 NODE1 NODE6) 1.0 (!PICKUP ROBOT1 BLOCK1) 1.0\n"
        "  (!MOVE ROBOT1 NODE6 NODE11) 1.0 (!PUTDOWN ROBOT1 BLOCK1 NODE11) 1.0))\n")


@pytest.mark.skipif(not EXAMPLES.is_dir(), reason=missing("SHOP2's examples", EXAMPLES))
@pytest.mark.parametrize("which, costs, name", [
    ("first", False, "log-ran-15-1.plans.txt"),
    ("all", False, "ordering-p1-all.plans.txt"),
    ("all", True, "ordering-p1-all.long-plans.txt"),
])
def test_printing_matches_recorded_shop2_printouts(which: str, costs: bool, name: str) -> None:
    ex = EXAMPLES
    if name.startswith("log"):
        dom = shop.read_domain(ex / "logistic" / "logistic.lisp")
        prob = shop.read_problems(ex / "logistic" / "Log_ran_problems_15.lisp")["LOG-RAN-15-1"]
    else:
        dom, probs = shop.read_file(ex / "toy" / "ordering-example.lisp")
        assert dom is not None
        prob = probs["P1"]
    plans = shop.find_plans(dom, prob, which=which).plans
    assert shop.format_plans_lisp(plans, with_costs=costs) + "\n" == (PRINTOUTS / name).read_text()


def test_cli_search_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    both = tmp_path / "costs.lisp"
    both.write_text("(defdomain d ((:operator (!expensive) () () () 10) (:operator (!cheap) () () () 1)"
                    " (:method (m) () ((!expensive))) (:method (m) () ((!cheap) (!cheap)))))"
                    "(defproblem p d () ((m)))")
    assert main([str(both), str(both), "--which", "all", "--format", "json"]) == 0
    assert [p["steps"] for p in json.loads(capsys.readouterr().out)["plans"]] == [
        ["(!EXPENSIVE)"], ["(!CHEAP)", "(!CHEAP)"]]
    assert main([str(both), str(both), "--optimize-cost", "--format", "steps"]) == 0
    assert capsys.readouterr().out.splitlines() == ["(!CHEAP)", "(!CHEAP)"]
    assert main([str(both), str(both), "--optimize-cost", "1"]) == 1
    assert capsys.readouterr().out.strip() == "NIL"
    loop = tmp_path / "loop.lisp"
    loop.write_text("(defdomain l ((:operator (!t) () () ()) (:method (f) () ((!t) (f)))))"
                    "(defproblem p l () ((f)))")
    assert main([str(loop), str(loop), "--time-limit", "0.2"]) == 1
    assert "time limit" in capsys.readouterr().err
