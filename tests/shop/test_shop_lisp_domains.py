"""Domains whose Lisp the planner runs: defuns, globals, companion files, SHOP2's API (issue 18).

Every case's expected plan was asked of SHOP2 2.11 under SBCL (the oracle,
``run-shop2.sh``; a companion file is put in front of the domain file, as
loading it first does) and recorded here, so the tests compare with the
recording; ``test_recordings_are_shop2s`` asks the oracle again where SBCL is
installed.  The files are in ``data/lisp_domains``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from shared_dirs import EXAMPLES, ORACLE, REFERENCE_PLANS, needs_oracle
from shop_suites import SKIP_REASON, available

import shop
from shop.loader import Library, load_source

DATA = Path(__file__).parent / "data" / "lisp_domains"
ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class LispCase:
    """A problem, the files it is read from (companion Lisp first), and SHOP2's plan (None: no plan)."""

    problem: str
    domain: str
    problem_file: str
    plan: tuple[str, ...] | None
    lisp: tuple[str, ...] = ()
    why: str = ""


CASES = [
    LispCase("P", "backtrack.lisp", "backtrack.lisp", ("(!REPORT 1 1)",),
             why="a setf made in a precondition that then fails survives the backtracking"),
    LispCase("P", "setfpre.lisp", "setfpre.lisp", ("(!STEP 0)", "(!STEP 1)", "(!DONE 1)"),
             why="defparameter globals read and (eval (setf *x* ?v)) in preconditions"),
    LispCase("P1", "graph-domain.lisp", "graph-problem.lisp",
             ("(!MOVE N0 N3)", "(!MOVE N3 N4)", "(!MOVE N4 N5)", "(!NOTE-TABLE 7)"),
             lisp=("graph-helpers.lisp",),
             why="a companion file's graph search over query-current-state; its hash table stored in a fact"),
    LispCase("P2", "graph-domain.lisp", "graph-problem.lisp", None, lisp=("graph-helpers.lisp",),
             why="the global hop limit makes the goal unreachable"),
    LispCase("P1", "odd.lisp", "odd.lisp", None,
             why="a method's lone last element is a precondition with an empty task list"),
    LispCase("P2", "odd.lisp", "odd.lisp", ("(!A)",), why="a lone label at the end of a method"),
    LispCase("P1", "odd2.lisp", "odd2.lisp", ("(!B)",), why="a lone () reduces the task to nothing"),
    LispCase("P2", "odd2.lisp", "odd2.lisp", ("(!A)", "(!B)")),
    LispCase("P", "trace.lisp", "trace.lisp", ("(!STEP HOME)",),
             why="SHOP2's printers in eval return T and write to the trace only"),
    LispCase("P1", "vargoal.lisp", "vargoal.lisp", ("(!ONE OK)",),
             why="a variable bound to a goal list is proved as that goal: (and ?g (all-true ?rest))"),
    LispCase("P2", "vargoal.lisp", "vargoal.lisp", ("(!ONE NO)",)),
    LispCase("P3", "vargoal.lisp", "vargoal.lisp", ("(!ONE OK)",),
             why="a problem whose task list is one task, not a list of tasks"),
    LispCase("P", "include.lisp", "include.lisp", ("(!OWN A)", "(!FROM-PART A)"),
             why="(:include NAME FILE) and (defdomain (NAME :option value) ...)"),
    LispCase("P0", "rest.lisp", "rest.lisp", ("(!DO-IT)",),
             why="a method head (relay . ?args) takes a task of no arguments; ?args is NIL"),
    LispCase("P1", "rest.lisp", "rest.lisp", ("(!DO-IT A)",)),
    LispCase("P3", "rest.lisp", "rest.lisp", ("(!DO-IT A B C)",),
             why="the rest variable passed on to a subtask (!do-it . ?args) spreads its list"),
    LispCase("PGO", "rest.lisp", "rest.lisp", ("(!DO-IT)", "(!DO-IT A)", "(!DO-IT A B C)"),
             why="one rest-variable method used for tasks of 0, 1 and 3 arguments in one plan"),
    LispCase("POP", "rest.lisp", "rest.lisp", ("(!DO-IT X Y)",),
             why="an operator head (!do-it . ?args): the step prints with the task's arguments"),
    LispCase("PRE", "rest.lisp", "rest.lisp", ("(!SAY (A B))",),
             why="the rest variable in a precondition (have . ?args); as an argument it is a list"),
    LispCase("PREFAIL", "rest.lisp", "rest.lisp", None),
    LispCase("PTWO", "rest.lisp", "rest.lisp", ("(!PAIR A (B C))",), why="(two ?a . ?rest)"),
    LispCase("PTWO1", "rest.lisp", "rest.lisp", ("(!PAIR A NIL)",)),
    LispCase("PTWO0", "rest.lisp", "rest.lisp", None,
             why="too few arguments for a dotted head: it does not apply (no arity error)"),
    LispCase("PDOT", "rest.lisp", "rest.lisp", ("(!DO-IT A B)",),
             why="a problem whose task list is one task for a rest-variable method"),
    LispCase("PDOT2", "rest.lisp", "rest.lisp", ("(!DO-IT A B C)",),
             why="a dotted task in the problem, (relay a . (b c))"),
    LispCase("Q3", "rest-few.lisp", "rest-few.lisp", ("(!OP2 A B C)", "(!CHK A (B C))"),
             why="a dotted operator head (!op2 ?a . ?r) and a dotted subtask (!op2 ?a . ?rest)"),
    LispCase("Q0", "rest-few.lisp", "rest-few.lisp", ("(!OP2 NONE)",),
             why="too few arguments for the first dotted method: SHOP2 tries the next one"),
    LispCase("QOP0", "rest-few.lisp", "rest-few.lisp", None,
             why="too few arguments for a dotted operator head: no plan, no error"),
    LispCase("P", "memo.lisp", "memo.lisp",
             ("(!OPEN D1)", "(!WALK D1)", "(!PICK BOX1)", "(!OPEN D2)", "(!WALK D2)", "(!PICK BOX2)"),
             why="axiom answers kept between proofs follow the facts they read (issue 25): a ground "
                 "goal and an all-satisfiers goal asked again after operators changed those facts"),
    LispCase("P", "memo-lisp.lisp", "memo-lisp.lisp", ("(!REPORT 3)",),
             why="an axiom whose proof runs Lisp is proved every time, even in the same state"),
    LispCase("P1", "protect-order.lisp", "protect-order.lisp",
             ("(!PROTECT (AT A L1))", "(!PROTECT (AT B L2))", "(!REPORT A)"),
             why="a move undone for violating a protection puts the fact it deleted first in the state's order"),
    LispCase("P3", "protect-order.lisp", "protect-order.lisp",
             ("(!PROTECT (AT A L1))", "(!PROTECT (AT B L2))", "(!REPORT B)"),
             why="without the undone move, the first fact of AT is B's"),
    *[LispCase(name, "eql.lisp", "eql.lisp", plan, why=why) for name, plan, why in [
        ("DEDUP", ("(!FLOAT 1.0)",), "satisfiers (1) and (1.0) are two: the second is tried when the first fails"),
        ("DEDUP2", ("(!INT 1)",), "reductions ((!INT 1.0)) and ((!INT 1)) are two (EQUAL)"),
        ("DEDUP-DOUBLE", ("(!FLOAT 1.0d0)",), "a single-float and a double-float are two facts, two satisfiers"),
        ("DEDUP-STRING", ('(!STRING "A")',), 'the string "A" and the symbol A are two facts, two satisfiers'),
        ("BAGOF", ('(!REPORT (1 1.0 "A" A))',), "bagof's satisfiers are told apart by EQUAL"),
        ("SETOF", ('(!REPORT (1.0 1 "A" A))',), "setof's values are told apart by EQUAL"),
        ("GROUND", ("(!NO 1.0)", "(!YES 1)"), "a ground goal (g 1.0) does not find the fact (g 1)"),
        ("GROUND-DOUBLE", ("(!NO 1.0d0)", "(!YES 1.0)"), ""),
        ("GROUND-ZERO", ("(!NO -0.0)", "(!YES 0.0)"), "-0.0 is not 0.0 (EQL)"),
        ("GROUND-RATIO", ("(!NO 0.5)", "(!YES 1/2)"), ""),
        ("GROUND-STRING", ('(!NO "ABC")', "(!YES ABC)", '(!YES "xyz")', "(!NO XYZ)"),
         "strings are EQUAL by their characters, never to a symbol"),
        ("GROUND2", ("(!NO 1.0)", "(!YES 1)"), "the same through the general prover (a head repeating ?v)"),
        ("GROUND-LIT", ("(!NO 1.0)",), "a literal 1.0 in the precondition"),
        ("INDEX", ("(!NO 1.0)", "(!NO 1.0)", "(!YES A)"), "(h ?y 1.0) does not match the fact (h a 1)"),
        ("LISTS", ("(!NO (1.0 2))", "(!NO (1.0 2))", "(!NO 1.0)", "(!YES (1 2))", "(!YES Z)", "(!YES 2)"),
         "lists are EQUAL element by element: (1.0 2) is not (1 2), bound or ground"),
        ("AXIOM", ("(!NO 1.0)", "(!YES 1)"), "an axiom head (one 1) does not unify with (one 1.0)"),
        ("MH", ("(!NO 1.0)", "(!YES 1)"), "a method head (mh 1) does not unify with the task (mh 1.0)"),
        ("ASSIGN", ("(!YES 1)", "(!YES 1)", '(!YES "A")'),
         "assign and assign* of a variable already bound compare by EQUALP: 1 is 1.0, \"A\" is \"a\""),
        ("DEL-CHECK", ("(!DEL 1.0)", "(!YES 1)"), "deleting (g 1.0) leaves the fact (g 1)"),
        ("ADD-DEL", ("(!ADD 1.0)", "(!DEL 1)", "(!YES 1.0)"), "(g 1.0) is added beside (g 1), which is deleted"),
        ("ADD-BOTH", ("(!ADD-BOTH)", "(!YES 1)", "(!YES 1.0)"), "an operator adding (g 1) and (g 1.0) adds both"),
        ("PROT", ("(!PROTECT 1)", "(!DEL 1.0)", "(!REPORT DONE)"),
         "deleting (g 1.0) does not violate the protection of (g 1)"),
        ("UNPROT", None, "protections of (g 1.0) and (g 1) are counted apart: (g 1) stays protected"),
        ("UNPROT-OTHER", ("(!PROTECT 1)", "(!UNPROTECT 2)", "(!DEL 1)", "(!REPORT DONE)"),
         "SHOP2 drops every protection when an operator removes a protection it does not count"),
        ("RATIO-INT", ("(!YES 2)", "(!NO 2.0)", "(!YES 2)"),
         "a ratio is read in lowest terms: the facts and goals 4/2 and 6/3 are the integer 2"),
    ]],
]


def _library(case: LispCase, warnings: list[shop.ShopSyntaxError] | None = None) -> Library:
    lib = Library()
    for name in case.lisp:
        lib.load_lisp(DATA / name)
    sink = warnings.append if warnings is not None else (lambda err: None)
    load_source(DATA / case.domain, lib, warn=sink)
    if case.problem_file != case.domain:
        load_source(DATA / case.problem_file, lib, warn=sink)
    return lib


def _plan(lib: Library, name: str, **kwargs: object) -> tuple[str, ...] | None:
    prob = lib.problems[name]
    dom = lib.domains[prob.domain_name or ""]
    result = shop.find_plans(dom, prob, **kwargs)  # type: ignore[arg-type]
    if not result.plans:
        return None
    return tuple(shop.format_term(s) for s in result.plans[0].steps)


def _shop(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "shop", *args], capture_output=True, text=True, timeout=120,
                          cwd=cwd, env=env, check=False)


@pytest.mark.parametrize("case", CASES, ids=[f"{c.domain}-{c.problem}" for c in CASES])
def test_plan_is_shop2s(case: LispCase) -> None:
    assert _plan(_library(case), case.problem) == case.plan, case.why


def test_every_run_starts_from_the_values_its_files_define() -> None:
    case = CASES[0]
    lib = _library(case)
    # the first run's incf and push would make the second report (!REPORT 2 2)
    assert _plan(lib, "P") == _plan(lib, "P") == case.plan


def test_companion_file_through_the_cli() -> None:
    done = _shop("--format", "steps", "--lisp", str(DATA / "graph-helpers.lisp"), str(DATA / "graph-domain.lisp"),
                 str(DATA / "graph-problem.lisp"), "P1")
    assert done.returncode == 0, done.stderr
    assert tuple(done.stdout.split("\n")[:4]) == CASES[2].plan


def test_printers_write_to_stderr_not_into_the_plan() -> None:
    path = str(DATA / "trace.lisp")
    done = _shop("--format", "steps", path, path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["(!STEP", "HOME)"]
    assert "((AT HOME))" in done.stderr and "going to HOME" in done.stderr and "1: (!STEP HOME)" in done.stderr


def test_lenient_by_default_strict_on_request() -> None:
    path = str(DATA / "odd.lisp")
    lenient = _shop("--format", "steps", path, path, "P2")
    assert lenient.returncode == 0 and lenient.stdout.strip() == "(!A)"
    assert f"warning: {path}:4:3: method M: branch 2 needs a precondition and a task list" in lenient.stderr
    assert _shop("--no-check", "--format", "steps", path, path, "P2").stdout == lenient.stdout
    strict = _shop("--strict", path, path, "P2")
    assert strict.returncode == 2 and strict.stdout == ""
    assert strict.stderr.startswith(f"{path}:4:3: method M: branch 2 needs a precondition and a task list")


@pytest.mark.parametrize("helper, words", [
    ("sandbox-write.lisp", ":3:3: WITH-OPEN-FILE is refused"),
    ("sandbox-run.lisp", ":3:4: the symbol SB-EXT:RUN-PROGRAM of the system package SB-EXT is refused"),
])
def test_a_helper_that_escapes_the_sandbox_is_refused_and_does_nothing(tmp_path: Path, helper: str,
                                                                      words: str) -> None:
    domain = str(DATA / "sandbox-domain.lisp")
    done = _shop("--lisp", str(DATA / helper), domain, domain, cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert f"{DATA / helper}{words}" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_precondition_that_never_returns_ends_with_the_time_limit() -> None:
    path = str(DATA / "spin.lisp")
    done = _shop("--time-limit", "0.5", path, path)
    assert done.returncode == 1
    assert "no plan found for problem P (time limit reached)" in done.stderr


@pytest.mark.skipif(not available(), reason=SKIP_REASON)
def test_sort_example_p5_runs_its_own_defun_through_the_cli() -> None:
    path = str(EXAMPLES / "toy" / "sort-example.lisp")
    done = _shop("--format", "steps", path, path, "p5")
    assert done.returncode == 0, done.stderr
    expected = (REFERENCE_PLANS / "toy" / "sort-example.p5.plan").read_text().split("\n")
    assert done.stdout.split("\n")[:-1] == [line for line in expected if line]


@pytest.mark.skipif(not available(), reason=SKIP_REASON)
def test_umt2_plans_with_the_cli_defaults() -> None:
    domain = str(EXAMPLES / "UMT2" / "UMT2.lisp")
    done = _shop("--format", "steps", domain, str(EXAMPLES / "UMT2" / "pfile1.lisp"))
    assert done.returncode == 0, done.stderr
    assert "warning: " in done.stderr and "!!DO-NOTHING" in done.stderr
    expected = (REFERENCE_PLANS / "UMT2" / "umt.pfile1.plan").read_text().split("\n")
    assert done.stdout.split("\n")[:-1] == [line for line in expected if line]


@pytest.mark.slow
@needs_oracle
@pytest.mark.parametrize("case", CASES, ids=[f"{c.domain}-{c.problem}" for c in CASES])
def test_recordings_are_shop2s(tmp_path: Path, case: LispCase) -> None:
    """SHOP2 reads the companion files first: here they are put in front of the domain file."""
    for path in DATA.iterdir():  # what the files include, beside them
        shutil.copy(path, tmp_path / path.name)
    domain = tmp_path / case.domain
    domain.write_text("".join((DATA / n).read_text() for n in (*case.lisp, case.domain)))
    problem = domain if case.problem_file == case.domain else DATA / case.problem_file
    done = subprocess.run([str(ORACLE), "--timeout", "120", str(domain), str(problem), case.problem],
                          capture_output=True, text=True, timeout=180, check=False)
    if case.plan is None:
        assert done.returncode == 1, done.stderr
    else:
        assert done.returncode == 0, done.stderr
        assert tuple(done.stdout.split("\n")[:-1]) == case.plan


def test_rest_variables_through_the_cli() -> None:
    path = str(DATA / "rest-few.lisp")
    done = _shop("--format", "steps", path, path, "Q3")
    assert done.returncode == 0 and done.stderr == ""
    assert done.stdout == "(!OP2 A B C)\n(!CHK A (B C))\n"


def test_calls_that_never_fit_a_rest_variable_head_are_warned_of() -> None:
    path = str(DATA / "rest-warn.lisp")
    done = _shop(path, path)
    assert done.returncode == 1
    assert f"warning: {path}:5:25: method M calls operator !OP2 with 1 arguments; it takes at least 2" in done.stderr
    assert f"warning: {path}:5:34: method M calls operator !ONE with 2 or more arguments; it takes 1" in done.stderr
    assert done.stderr.count("warning: ") == 3  # (!op2 a . ?x) and (!one . ?x) may fit: no warning
    strict = _shop("--strict", path, path)
    assert strict.returncode == 2 and strict.stderr.startswith(f"{path}:5:25: method M calls operator !OP2")
