"""The planner stops itself at its time limit even inside one long proof.

Each problem below has a single precondition (or axiom, quantifier, set
collection, evaluation) whose proof tries about 10^7 combinations of ten
items before it fails: seconds of work with no search node in between
(10^6 no longer sufficed: the compiled preconditions prove that many in
about 0.25 s, close to the limit), so the planner's node-level time check never runs meanwhile. The
prover's own countdown must notice the deadline. Without it these runs
finish the proof (and some then find a plan), so ``timed_out`` is False.
"""

from __future__ import annotations

import threading
import time

import pytest

import shop

ITEMS = " ".join(f"(item i{k})" for k in range(10))
SEVEN = "(item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (item ?g)"
VARS = "(?a ?b ?c ?d ?e ?f ?g)"

#: Name -> (domain body, task): every one of them is about 10^7 combinations of proof.
CASES = {
    "method precondition": (f"(:method (ponder) ({SEVEN} (never)) ((!noop)) () ((!noop)))", "(ponder)"),
    "operator precondition": (f"(:operator (!try) ({SEVEN} (never)) () ())", "(!try)"),
    "axiom": (f"(:- (combo) ({SEVEN} (never))) (:method (ponder) ((combo)) ((!noop)) () ((!noop)))", "(ponder)"),
    "forall": (f"(:method (ponder) ((forall {VARS} ({SEVEN}) ((item ?a)))) ((!noop)))", "(ponder)"),
    "exists": (f"(:method (ponder) ((exists {VARS} ({SEVEN}) ((never)))) ((!noop)) () ((!noop)))", "(ponder)"),
    "call": (f"(:method (ponder) ({SEVEN} (call > 0 1)) ((!noop)) () ((!noop)))", "(ponder)"),
    "setof": (f"(:method (ponder) ((setof ?a (and {SEVEN}) ?all)) ((!noop)))", "(ponder)"),
}
LIMIT_S = 0.2
#: Far below the ~11 million inferences each whole proof takes; the run must end well before (the
#: fastest prover here makes about 4 million a second, so the limit allows under a million).
MOST_INFERENCES = 5_000_000
#: Generous: a loaded machine may be slow, but a planner that waited for the proof would take seconds.
SLACK_S = 2.0


def _planner_inputs(body: str, task: str) -> tuple[shop.Domain, shop.Problem]:
    domain = shop.read_domain(f"(defdomain big ((:operator (!noop) () () ()) {body}))")
    problem = shop.read_problems(f"(defproblem p big ({ITEMS}) ({task}))")["P"]
    return domain, problem


@pytest.mark.parametrize("name", list(CASES))
def test_a_proof_over_a_million_combinations_stops_at_the_time_limit(name: str) -> None:
    domain, problem = _planner_inputs(*CASES[name])
    started = time.monotonic()
    result = shop.find_plans(domain, problem, time_limit_s=LIMIT_S, plan_tree=False)
    elapsed = time.monotonic() - started
    assert result.timed_out and not result.plans
    assert result.stats.inferences < MOST_INFERENCES
    assert LIMIT_S <= elapsed < LIMIT_S + SLACK_S


def test_a_cancel_set_during_a_proof_stops_it() -> None:
    domain, problem = _planner_inputs(*CASES["method precondition"])
    cancel = threading.Event()
    timer = threading.Timer(0.1, cancel.set)
    timer.start()
    try:
        result = shop.find_plans(domain, problem, cancel=cancel, plan_tree=False)
    finally:
        timer.cancel()
    assert result.timed_out and not result.plans
    assert result.stats.inferences < MOST_INFERENCES


def test_the_same_planner_state_plans_normally_after_a_timed_out_run() -> None:
    """The deadline is the run's: a later run without one, on the same domain, is not stopped."""
    domain, problem = _planner_inputs("(:method (ponder) ((item ?a)) ((!noop)))", "(ponder)")
    slow_domain, slow_problem = _planner_inputs(*CASES["operator precondition"])
    assert shop.find_plans(slow_domain, slow_problem, time_limit_s=0.05, plan_tree=False).timed_out
    result = shop.find_plans(domain, problem, plan_tree=False)
    assert not result.timed_out and [p.steps for p in result.plans] == [(("!NOOP",),)]
