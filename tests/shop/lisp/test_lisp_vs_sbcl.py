"""Generated expressions print the same under our interpreter and under SBCL.

Hypothesis draws batches of arithmetic, list and hash-table expressions as
Lisp text; one SBCL process evaluates each batch.  Derandomised and
modest in size, so a CI run is quick and repeatable.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from lisp_oracle import HAVE_SBCL, SKIP_REASON, compare

from shop.terms import SingleFloat, format_double, format_single

pytestmark = [pytest.mark.sbcl, pytest.mark.skipif(not HAVE_SBCL, reason=SKIP_REASON)]

# No shrinking: every mismatch of a batch is reported with both printed values.
BATCHES = settings(max_examples=4, deadline=None, database=None, derandomize=True,
                   phases=[Phase.explicit, Phase.generate],
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# -- numbers -------------------------------------------------------------------------

integers = st.one_of(st.integers(-1000, 1000), st.integers(-(2 ** 70), 2 ** 70)).map(str)
ratios = st.tuples(st.integers(-60, 60), st.integers(1, 60)).map(lambda p: f"{p[0]}/{p[1]}")
singles = st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False, width=32).map(
    lambda x: format_single(SingleFloat(x)))
doubles = st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False).map(format_double)
numbers = st.one_of(integers, ratios, singles, doubles)


def _arith(sub: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binary = st.tuples(st.sampled_from(["+", "-", "*", "/", "max", "min"]), sub, sub).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})")
    unary = st.tuples(st.sampled_from(["abs", "1+", "1-", "-", "float"]), sub).map(lambda t: f"({t[0]} {t[1]})")
    power = st.tuples(sub, st.integers(-3, 4)).map(lambda t: f"(expt {t[0]} {t[1]})")
    return st.one_of(binary, unary, power)


arith = st.recursive(numbers, _arith, max_leaves=5)

number_exprs = st.one_of(
    arith,
    st.tuples(st.sampled_from(["floor", "ceiling", "truncate", "round"]), arith, arith).map(
        lambda t: f"(multiple-value-list ({t[0]} {t[1]} {t[2]}))"),
    st.tuples(st.sampled_from(["floor", "round", "truncate", "ffloor"]), arith).map(
        lambda t: f"(multiple-value-list ({t[0]} {t[1]}))"),
    st.tuples(st.sampled_from(["mod", "rem"]), arith, arith).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(st.sampled_from(["<", "<=", "=", "/=", ">", ">="]), arith, arith).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(st.sampled_from(["zerop", "plusp", "minusp", "numberp", "integerp", "rationalp", "floatp"]),
              arith).map(lambda t: f"({t[0]} {t[1]})"),
    st.tuples(st.sampled_from(["evenp", "oddp", "isqrt", "integer-length"]), st.integers(0, 10 ** 12)).map(
        lambda t: f"({t[0]} {t[1]})"),
    st.tuples(st.sampled_from(["gcd", "lcm"]), st.integers(-10 ** 6, 10 ** 6), st.integers(-10 ** 6, 10 ** 6)).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"),
    arith.map(lambda e: f"(sqrt (abs {e}))"),
    arith.map(lambda e: f'(format nil "~a ~s ~d" {e} {e} {e})'),
)


@BATCHES
@given(st.lists(number_exprs, min_size=60, max_size=60))
def test_arithmetic_prints_as_sbcl(exprs: list[str]) -> None:
    compare(exprs)


# -- lists ---------------------------------------------------------------------------

atoms = st.one_of(st.integers(-5, 5).map(str), st.sampled_from(["a", "b", "c", "nil"]))
flat = st.lists(atoms, max_size=6).map(lambda xs: "(list " + " ".join(xs) + ")")
nested = st.lists(st.one_of(atoms, flat), max_size=4).map(lambda xs: "(list " + " ".join(xs) + ")")
small_int = st.integers(0, 6).map(str)
numlist = st.lists(st.integers(-9, 9).map(str), max_size=7).map(lambda xs: "(list " + " ".join(xs) + ")")

list_exprs = st.one_of(
    st.tuples(st.sampled_from(["length", "reverse", "first", "rest", "second", "last", "butlast", "copy-list",
                               "copy-tree", "remove-duplicates", "consp", "listp", "null", "endp"]), nested).map(
        lambda t: f"({t[0]} {t[1]})"),
    st.tuples(st.sampled_from(["append", "union", "intersection", "set-difference", "equal", "tree-equal-ish"]),
              flat, flat).map(lambda t: f"({'equalp' if t[0] == 'tree-equal-ish' else t[0]} {t[1]} {t[2]})"),
    st.tuples(st.sampled_from(["member", "remove", "position", "find", "count", "adjoin", "delete"]), atoms,
              flat).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(atoms, flat).map(lambda t: f"(remove {t[0]} {t[1]} :count 1 :from-end t)"),
    st.tuples(st.sampled_from(["nth", "nthcdr"]), small_int, nested).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(small_int, small_int, flat).map(lambda t: f"(subseq {t[2]} (min {t[0]} (length {t[2]})) "
                                                     f"(min (max {t[0]} {t[1]}) (length {t[2]})))"),
    st.tuples(atoms, nested).map(lambda t: f"(cons {t[0]} {t[1]})"),
    st.tuples(atoms, atoms, flat).map(lambda t: f"(list* {t[0]} {t[1]} {t[2]})"),
    numlist.map(lambda x: f"(sort (copy-list {x}) #'<)"),
    numlist.map(lambda x: f"(stable-sort (copy-list {x}) #'> :key #'abs)"),
    numlist.map(lambda x: f"(reduce #'+ {x} :initial-value 0)"),
    numlist.map(lambda x: f"(reduce #'list {x} :from-end t)"),
    numlist.map(lambda x: f"(mapcar #'1+ {x})"),
    numlist.map(lambda x: f"(mapcar #'list {x} (reverse {x}))"),
    numlist.map(lambda x: f"(remove-if #'evenp {x})"),
    numlist.map(lambda x: f"(count-if #'plusp {x})"),
    numlist.map(lambda x: f"(list (some #'minusp {x}) (every #'minusp {x}) (notany #'zerop {x}))"),
    numlist.map(lambda x: f"(loop for e in {x} when (oddp e) collect e into odd else sum e into even "
                          f"finally (return (list odd even)))"),
    numlist.map(lambda x: f"(let ((acc nil)) (dolist (e {x} acc) (push (* e e) acc)))"),
    numlist.map(lambda x: f"(let ((l {x})) (when l (setf (car (last l)) 'end)) (nreverse l))"),
    st.tuples(numlist, numlist).map(lambda t: f"(mapcar (lambda (a b) (list b a)) {t[0]} {t[1]})"),
    st.tuples(atoms, numlist).map(lambda t: f"(assoc {t[0]} (mapcar (lambda (x) (cons x (* x x))) {t[1]}))"),
    st.tuples(atoms, nested).map(lambda t: f"(subst 'new {t[0]} {t[1]})"),
    nested.map(lambda x: f"(format nil \"~a|~s|~{{~a~^,~}}\" {x} {x} {x})"),
)


@BATCHES
@given(st.lists(list_exprs, min_size=60, max_size=60))
def test_list_functions_print_as_sbcl(exprs: list[str]) -> None:
    compare(exprs)


# -- hash tables ------------------------------------------------------------------------

keys = {
    "eq": st.one_of(st.integers(-4, 4).map(str), st.sampled_from(["'a", "'b", "'c", "'d"])),
    "eql": st.one_of(st.integers(-4, 4).map(str), st.sampled_from(["'a", "'b", "1.0", "2.5", "1/2", "#\\a"])),
    "equal": st.one_of(st.integers(-3, 3).map(str), st.sampled_from(["'a", '"a"', '"A"', "'(1 2)", "(list 1 2)",
                                                                     "'(a . b)", "1.0"])),
    "equalp": st.one_of(st.integers(-3, 3).map(str), st.sampled_from(["'a", '"a"', '"A"', "1.0", "1", "1/2",
                                                                      "0.5", "'(1 \"x\")", "#\\a", "#\\A"])),
}


@st.composite
def table_programs(draw: st.DrawFn) -> str:
    test = draw(st.sampled_from(sorted(keys)))
    key = keys[test]
    ops = []
    for _ in range(draw(st.integers(1, 14))):
        kind = draw(st.sampled_from(["put", "put", "put", "rem", "incf", "push"]))
        k = draw(key)
        if kind == "put":
            ops.append(f"(setf (gethash {k} h) {draw(st.integers(0, 99))})")
        elif kind == "rem":
            ops.append(f"(remhash {k} h)")
        elif kind == "incf":
            ops.append(f"(incf (gethash {k} h 0) {draw(st.integers(1, 5))})")
        else:
            ops.append(f"(push {draw(st.integers(0, 9))} (gethash {k} h))")
    probe = draw(key)
    return (f"(let ((h (make-hash-table :test '{test}))) {' '.join(ops)} "
            f"(list (hash-table-count h) (multiple-value-list (gethash {probe} h)) "
            f"(let (r) (maphash (lambda (k v) (push (list k v) r)) h) (nreverse r)) "
            f"(loop for k being the hash-keys of h using (hash-value v) collect (cons k v))))")


@BATCHES
@given(st.lists(table_programs(), min_size=40, max_size=40))
def test_hash_tables_print_as_sbcl(exprs: list[str]) -> None:
    compare(exprs)


# -- control flow, scoping and closures -----------------------------------------------------

small = st.integers(-3, 3).map(str)


def _exprs(depth: int) -> st.SearchStrategy[str]:
    leaves = st.one_of(small, st.sampled_from(["x", "y", "(length acc)"]))
    if depth == 0:
        return leaves
    sub = _exprs(depth - 1)
    tests = _tests(depth - 1)
    return st.one_of(
        leaves,
        st.tuples(st.sampled_from(["+", "-", "*", "max"]), sub, sub).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(tests, sub, sub).map(lambda t: f"(if {t[0]} {t[1]} {t[2]})"),
        st.tuples(sub, sub).map(lambda t: f"(let ((x {t[0]})) (+ x {t[1]}))"),
        st.tuples(tests, sub, sub).map(lambda t: f"(block b (when {t[0]} (return-from b {t[1]})) {t[2]})"),
        st.tuples(sub, sub).map(lambda t: f"(prog1 {t[0]} (setq x {t[1]}))"),
        st.tuples(sub, sub).map(lambda t: f"(funcall (lambda (a) (+ a y)) {t[0]})"),
        sub.map(lambda e: f"(or (find {e} acc) -1)"),
    )


def _tests(depth: int) -> st.SearchStrategy[str]:
    sub = _exprs(depth) if depth > 0 else st.one_of(small, st.sampled_from(["x", "y"]))
    return st.one_of(
        st.tuples(st.sampled_from(["<", "=", ">="]), sub, sub).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        sub.map(lambda e: f"(evenp {e})"),
        st.just("(null acc)"),
        st.just("(consp acc)"),
    )


def _stmts(depth: int) -> st.SearchStrategy[str]:
    expr = _exprs(min(depth, 2))
    test = _tests(min(depth, 1))
    simple = st.one_of(
        expr.map(lambda e: f"(setq x {e})"),
        expr.map(lambda e: f"(incf y {e})"),
        expr.map(lambda e: f"(push {e} acc)"),
        st.just("(when acc (pop acc))"),
        st.just("(push (let ((k x)) (lambda () k)) fs)"),
        st.just("(push (lambda () x) fs)"),
    )
    if depth == 0:
        return simple
    body = st.lists(_stmts(depth - 1), min_size=1, max_size=3).map(" ".join)
    return st.one_of(
        simple,
        st.tuples(test, body).map(lambda t: f"(when {t[0]} {t[1]})"),
        st.tuples(test, body, body).map(lambda t: f"(if {t[0]} (progn {t[1]}) (progn {t[2]}))"),
        st.tuples(st.integers(0, 3), body).map(lambda t: f"(dotimes (i {t[0]}) (incf y i) {t[1]})"),
        body.map(lambda b: f"(dolist (e '(1 2 3)) (push e acc) {b})"),
        st.tuples(st.integers(0, 3), body, test).map(
            lambda t: f"(loop for j below {t[0]} do {t[1]} (when {t[2]} (loop-finish)))"),
        st.tuples(body, test).map(lambda t: f"(block blk {t[0]} (when {t[1]} (return-from blk)) (setq x 0))"),
        st.tuples(expr, body).map(lambda t: f"(let ((x {t[0]})) {t[1]} (push x acc))"),
        st.tuples(expr, body).map(lambda t: f"(flet ((f (a) (+ a x))) {t[1]} (setq y (f {t[0]})))"),
        st.tuples(body, expr).map(lambda t: f"(funcall (lambda (x) {t[0]} (push x acc)) {t[1]})"),
        st.tuples(body, test).map(lambda t: f"(do ((n 0 (1+ n))) ((or (> n 2) {t[1]})) {t[0]})"),
    )


programs = st.lists(_stmts(3), min_size=1, max_size=4).map(
    lambda ss: f"(let ((x 1) (y 2) (acc nil) (fs nil)) {' '.join(ss)} "
               f"(list x y acc (mapcar #'funcall fs)))")


@BATCHES
@given(st.lists(programs, min_size=40, max_size=40))
def test_control_flow_and_closures_print_as_sbcl(exprs: list[str]) -> None:
    compare(exprs)
