"""Domains and problems whose proofs nest N levels deep, one per recursive path of the prover.

Run as a script, in a child process (a stack overflow kills the process, it
cannot be caught):

    python deep_shapes.py SHAPE N STACK_KIB [--unguarded] [--main] [--recursion-limit L]

reads the SHAPE domain and problem of size N in the main thread, plans it in
a thread started with a stack of STACK_KIB KiB (``--main``: in the main
thread) and prints one line,
``plans K`` or ``RecursionError <message>`` (or ``ShopError ...``).
``--unguarded`` turns the prover's depth guard off (``shop.stack``), to
find where the stack itself gives out (benchmarks/prover_stack.py).  Used
by tests/shop/test_shop_deep_proofs.py and benchmarks/prover_stack.py.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

_NOOP = "(:operator (!noop) () () ())"


def _chain_facts(n: int) -> str:
    return " ".join(f"(next n{i} n{i + 1})" for i in range(n))


_REACH = "(:- (reach ?x ?z) ((next ?x ?z)) ((next ?x ?y) (reach ?y ?z)))"


def reach_ground(n: int) -> tuple[str, str]:
    """A method precondition proving the ground (reach n0 nN): compiled chains, memoized axioms."""
    return (f"(defdomain d ({_NOOP} {_REACH} (:method (go ?x ?z) ((reach ?x ?z)) ((!noop)))))",
            f"(defproblem p d ({_chain_facts(n)}) ((go n0 n{n})))")


def reach_operator(n: int) -> tuple[str, str]:
    """An operator precondition (one satisfier, the general prover) proving a ground reach."""
    return (f"(defdomain d ((:operator (!go ?x ?z) ((reach ?x ?z)) () ()) {_REACH}))",
            f"(defproblem p d ({_chain_facts(n)}) ((!go n0 n{n})))")


def reach_first(n: int) -> tuple[str, str]:
    """``(:first (reach n0 ?z))`` with the last node only reachable: the axiom searched, one satisfier."""
    return (f"(defdomain d ({_NOOP} (:- (reach ?x ?z) ((next ?x ?y) (reach ?y ?z)) ((end ?x) (same ?x ?z)))"
            "(:- (same ?x ?x) ()) (:method (go ?x) (:first (reach ?x ?z)) ((!noop)))))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((go n0)))")


def reach_open(n: int) -> tuple[str, str]:
    """All satisfiers of (reach n0 ?z), an impure axiom (a ``call``): the axiom searched, all satisfiers."""
    return (f"(defdomain d ({_NOOP} (:- (reach ?x ?z) ((next ?x ?y) (reach ?y ?z)) ((end ?x) (eval t)"
            "(same ?x ?z))) (:- (same ?x ?x) ()) (:method (go ?x) ((reach ?x ?z)) ((!noop)))))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((go n0)))")


def reach_tabled(n: int) -> tuple[str, str]:
    """All satisfiers of (reach n0 ?z), a pure axiom: tabled rows."""
    return (f"(defdomain d ({_NOOP} (:- (reach ?x ?z) ((next ?x ?y) (reach ?y ?z)) ((end ?x) (same ?x ?z)))"
            "(:- (same ?x ?x) ()) (:method (go ?x) ((reach ?x ?z)) ((!noop)))))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((go n0)))")


def conjunction(n: int) -> tuple[str, str]:
    """A precondition of N goals (the first an ``or``, so the general prover goes through them all)."""
    goals = " ".join("(q a)" for _ in range(n))
    return (f"(defdomain d ({_NOOP} (:method (go) ((or (q a)) {goals}) ((!noop)))))",
            "(defproblem p d ((q a)) ((go)))")


def compiled_conjunction(n: int) -> tuple[str, str]:
    """A precondition of N ground goals, for a ground task: the compiled chain (then the general prover)."""
    goals = " ".join("(q ?x)" for _ in range(n))
    return (f"(defdomain d ({_NOOP} (:method (go ?x) ({goals}) ((!noop)))))",
            "(defproblem p d ((q a)) ((go a)))")


def _nested(n: int, wrap: Callable[[str], str], inner: str = "(q a)") -> str:
    text = inner
    for _ in range(n):
        text = wrap(text)
    return text


def nested_not(n: int) -> tuple[str, str]:
    """(not (not ... (q a))) N deep (N even: it holds)."""
    pre = _nested(n + n % 2, lambda t: f"(not {t})")
    return f"(defdomain d ({_NOOP} (:method (go) ({pre}) ((!noop)))))", "(defproblem p d ((q a)) ((go)))"


def nested_and(n: int) -> tuple[str, str]:
    """(and (and ... (q a))) N deep."""
    pre = _nested(n, lambda t: f"(and {t})")
    return f"(defdomain d ({_NOOP} (:method (go) ({pre}) ((!noop)))))", "(defproblem p d ((q a)) ((go)))"


def nested_or(n: int) -> tuple[str, str]:
    """(or (or ... (q a))) N deep."""
    pre = _nested(n, lambda t: f"(or {t})")
    return f"(defdomain d ({_NOOP} (:method (go) ({pre}) ((!noop)))))", "(defproblem p d ((q a)) ((go)))"


def nested_imply(n: int) -> tuple[str, str]:
    """(imply (q a) (imply (q a) ... (q a))) N deep."""
    pre = _nested(n, lambda t: f"(imply (q a) {t})")
    return f"(defdomain d ({_NOOP} (:method (go) ({pre}) ((!noop)))))", "(defproblem p d ((q a)) ((go)))"


def nested_forall(n: int) -> tuple[str, str]:
    """(forall (?v) ((q ?v)) (forall ... (q a))) N deep, in a ground task's precondition (compiled chains)."""
    pre = _nested(n, lambda t: f"(forall (?v) ((q ?v)) {t})")
    return (f"(defdomain d ({_NOOP} (:method (go ?x) ((q ?x) {pre}) ((!noop)))))",
            "(defproblem p d ((q a)) ((go a)))")


def nested_axiom_body(n: int) -> tuple[str, str]:
    """An axiom whose body nests N ``and`` deep (the purity walk follows it), proved ground."""
    body = _nested(n, lambda t: f"(and {t})", "(q ?x)")
    return (f"(defdomain d ({_NOOP} (:- (p ?x) {body}) (:method (go ?x) ((p ?x)) ((!noop)))))",
            "(defproblem p d ((q a)) ((go a)))")


def nested_network(n: int) -> tuple[str, str]:
    """A method recursing before its step: the task network nests N levels (the planner's, not a proof)."""
    return (f"(defdomain d ({_NOOP} (:method (down ?x) ((next ?x ?y)) ((down ?y) (!noop)) ((end ?x)) ())))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((down n0)))")


def nested_unordered_network(n: int) -> tuple[str, str]:
    """As :func:`nested_network` with an ``:unordered`` body: the network nests N ``:unordered`` levels."""
    return (f"(defdomain d ({_NOOP} (:method (down ?x) ((next ?x ?y)) ((:unordered (down ?y) (!noop))) "
            "((end ?x)) ())))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((down n0)))")


def nested_mixed_network(n: int) -> tuple[str, str]:
    """A body nesting ``:unordered`` in ``:ordered``: the network alternates the two, 2N levels."""
    return (f"(defdomain d ({_NOOP} (:method (down ?x) ((next ?x ?y)) ((:ordered (:unordered (down ?y) (!noop)) "
            f"(!noop))) ((end ?x)) ())))",
            f"(defproblem p d ({_chain_facts(n)} (end n{n})) ((down n0)))")


def nested_task_list(n: int) -> tuple[str, str]:
    """A problem whose task list itself nests N ``:ordered`` levels around one task."""
    tasks = _nested(n, lambda t: f"(:ordered {t} (!noop))", "(!noop)")
    return f"(defdomain d ({_NOOP}))", f"(defproblem p d () {tasks})"


def lisp_call(n: int) -> tuple[str, str]:
    """A ``call`` of a Lisp function recursing N deep, from a precondition."""
    lisp = "(defun down (k) (if (= k 0) t (down (- k 1))))"
    return (f"{lisp} (defdomain d ({_NOOP} (:method (go) ((call down {n})) ((!noop)))))",
            "(defproblem p d () ((go)))")


SHAPES: dict[str, Callable[[int], tuple[str, str]]] = {
    "reach-ground": reach_ground,
    "reach-operator": reach_operator,
    "reach-first": reach_first,
    "reach-open": reach_open,
    "reach-tabled": reach_tabled,
    "conjunction": conjunction,
    "compiled-conjunction": compiled_conjunction,
    "nested-not": nested_not,
    "nested-and": nested_and,
    "nested-or": nested_or,
    "nested-imply": nested_imply,
    "nested-forall": nested_forall,
    "nested-axiom-body": nested_axiom_body,
    "lisp-call": lisp_call,
    "nested-network": nested_network,
    "nested-unordered-network": nested_unordered_network,
    "nested-mixed-network": nested_mixed_network,
    "nested-task-list": nested_task_list,
}
"""Every shape, by name."""


def read(shape: str, n: int) -> tuple[Any, Any]:
    """SHAPE's domain and problem of size N, read (in the caller's thread)."""
    import shop

    domain, problem = SHAPES[shape](n)
    return shop.read_library([domain], check=False).domains["D"], shop.read_problems(problem)["P"]


def plan(domain: Any, problem: Any) -> str:
    """The outcome of planning PROBLEM in DOMAIN, in one line."""
    import shop

    try:
        return f"plans {len(shop.find_plans(domain, problem).plans)}"
    except RecursionError as e:
        return f"RecursionError {e}"
    except shop.ShopError as e:
        return f"ShopError {type(e).__name__}: {' '.join(str(e).split())[:300]}"


def main(argv: list[str]) -> int:
    shape, n, kib = argv[0], int(argv[1]), int(argv[2])
    import shop.stack

    if "--recursion-limit" in argv:
        sys.setrecursionlimit(int(argv[argv.index("--recursion-limit") + 1]))
    if "--unguarded" in argv:
        shop.stack.proof_depth_limit = lambda: sys.maxsize  # type: ignore[assignment]
    out: list[str] = []
    domain, problem = read(shape, n)  # in the main thread: reading is not what is measured
    if "--main" in argv:
        out.append(plan(domain, problem))
    else:
        threading.stack_size(kib * 1024)
        t = threading.Thread(target=lambda: out.append(plan(domain, problem)))
        t.start()
        t.join()
    print(out[0] if out else "no outcome")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
