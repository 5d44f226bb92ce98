"""Hostile forms end at the run's limits: every builtin polls the fuel and charges the memory cap.

Each form of :mod:`hostile` runs through :meth:`Interpreter.evaluate` (the
entry point the planner uses) under a short deadline and a small memory
cap.  It must end with its typed, one-line error (or, for ``sxhash``, a
value), having used no more CPU time than the deadline allows plus half a
second (CPU time, not wall time, so a loaded machine cannot fail it: an
unpolled walk runs on after the deadline and a machine's load cannot make
one end sooner), and with Python's traced allocations never above the cap
plus a margin for the interpreter itself.
"""

from __future__ import annotations

import gc
import time
import tracemalloc

import pytest
from hostile import ERROR, FORMS, LIMIT, PRELUDE, REFUSED, VALUE, Hostile
from lisp_run import form, interpreter, run

from shop.lisp import (
    Limits,
    LispError,
    LispFuelError,
    LispMemoryLimit,
    LispRuntimeError,
    LispSandboxError,
    LispTimeLimit,
)

SECONDS = 0.5
CAP = 32 << 20
MARGIN = 24 << 20
"""What the interpreter may hold beyond the cap: its own structures, a DAG's conses, the traceback."""

_KINDS: dict[str, tuple[type[LispError], ...]] = {
    LIMIT: (LispFuelError,), REFUSED: (LispSandboxError,),
    ERROR: (LispRuntimeError, LispFuelError),  # a car-circular walk: the stack or the clock, whichever is first
}


def test_there_are_forty_hostile_forms_or_more_in_every_class() -> None:
    assert len(FORMS) >= 40
    classes = {h.cls for h in FORMS}
    assert classes == {"shared-walk", "shared-print", "circular", "big-integer", "format-padding",
                       "sequences"}


@pytest.mark.parametrize("hostile", FORMS, ids=[h.id for h in FORMS])
def test_a_hostile_form_ends_within_its_limits(hostile: Hostile) -> None:
    run_ = interpreter(PRELUDE, limits=Limits.within(3600))
    f = form(hostile.text)
    run_.fuel.limits = Limits.within(SECONDS, memory_bytes=CAP)
    # The test session's own objects (every module pytest collected) move to the permanent generation, so
    # the collector's passes during the form are over what the form allocates, as in a planner's worker;
    # the collector itself keeps running.
    gc.collect()
    gc.freeze()
    tracemalloc.start()
    cpu = time.process_time()
    outcome: object
    try:
        outcome = run_.evaluate(f)
    except LispError as e:
        outcome = e
    finally:
        cpu = time.process_time() - cpu
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        gc.unfreeze()
    if hostile.expect == VALUE:
        assert not isinstance(outcome, LispError), outcome
    else:
        assert isinstance(outcome, _KINDS[hostile.expect]), f"{hostile.text} gave {outcome!r}"
        assert "\n" not in str(outcome) and len(str(outcome)) < 3000
    assert cpu <= SECONDS + 0.5, f"{hostile.text} ran {cpu:.2f} s of CPU under a {SECONDS} s limit"
    assert peak <= CAP + MARGIN, f"{hostile.text} peaked at {peak >> 20} MiB under a {CAP >> 20} MiB cap"


def test_equal_on_a_24_level_shared_list_ends_at_the_deadline() -> None:
    # the case: built with let/dotimes/setq/list, then compared (each level doubles the cost)
    with pytest.raises(LispTimeLimit):
        run("(let ((x (list 1)) (y (list 1))) (dotimes (i 40) (setq x (list x x) y (list y y))) (equal x y))",
            limits=Limits.within(0.3))


def test_printing_a_24_level_shared_list_stops_at_the_memory_cap_or_the_deadline() -> None:
    with pytest.raises((LispMemoryLimit, LispTimeLimit)):
        run("(let ((x (list 1))) (dotimes (i 40) (setq x (list x x))) (length (prin1-to-string x)))",
            limits=Limits.within(5, memory_bytes=8 << 20))


def test_a_shared_list_that_fits_is_still_equal_and_prints_in_full() -> None:
    assert run("(let ((x (list 1)) (y (list 1))) (dotimes (i 10) (setq x (list x x) y (list y y))) (equal x y))") \
        == "T"
    assert run("(let ((x (list 1))) (dotimes (i 3) (setq x (list x x))) (prin1-to-string x))") == \
        '"((((1) (1)) ((1) (1))) (((1) (1)) ((1) (1))))"'


@pytest.mark.parametrize(("text", "printed"), [
    ("(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (prin1-to-string (list l l)))", '"(#1=(1 2 . #1#) #1#)"'),
    ("(let ((l (list 1 2))) (prin1-to-string (list l l)))", '"(#1=(1 2) #1#)"'),
    ("(let ((l (list 1 2))) (setf (car l) l) (prin1-to-string l))", '"#1=(#1# 2)"'),
    ("(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (format nil \"~a\" l))", '"#1=(1 2 . #1#)"'),
])
def test_circular_structure_prints_with_labels_under_print_circle(text: str, printed: str) -> None:
    # what SBCL prints for the same forms with *print-circle* true
    assert run(f"(let ((*print-circle* t)) {text})") == printed


def test_circular_structure_is_refused_without_print_circle() -> None:
    with pytest.raises(LispSandboxError) as info:
        run("(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (format nil \"~a\" l))")
    assert "*print-circle*" in str(info.value)


def test_shared_but_acyclic_structure_prints_in_full_without_print_circle() -> None:
    assert run("(let ((l (list 1 2))) (prin1-to-string (list l l)))") == '"((1 2) (1 2))"'


def test_a_type_error_about_a_circular_list_is_one_short_line() -> None:
    with pytest.raises(LispRuntimeError) as info:
        run("(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (symbol-name (list l l)))")
    assert str(info.value).endswith(
        "symbol-name: expected a symbol, found (#1=(1 2 . #1#) #1#) in (SYMBOL-NAME (LIST L L))")


def test_a_type_error_about_a_huge_list_is_cut_short() -> None:
    with pytest.raises(LispRuntimeError) as info:
        run("(symbol-name (make-list 100000 :initial-element 'abcdefgh))")
    assert len(str(info.value)) < 2500 and " ...)" not in str(info.value) and "ABCDEFGH ..." in str(info.value)


def test_format_reads_v_parameters_before_the_argument() -> None:
    # SBCL: "    1|000042|   1.50|2.50"
    assert run("(format nil \"~v@A|~v,'0D|~v,2F|~,,v$\" 5 1 6 42 7 1.5 3 2.5)") == '"    1|000042|   1.50|2.50"'


def test_format_padding_below_the_cap_is_exact() -> None:
    assert run("(length (format nil \"~100000A\" 1))") == "100000"
    assert run("(format nil \"~10,3,2,'*A|~5,,,'-@A|\" 'ab 1)") == '"AB********|----1|"'


@pytest.mark.parametrize(("text", "value"), [
    ("(format nil \"~3R\" 100)", '"10201"'),
    ("(format nil \"~36R\" 1295)", '"ZZ"'),
    ("(format nil \"~2R\" 10)", '"1010"'),
    ("(format nil \"~16R\" 255)", '"FF"'),
    ("(format nil \"~7R\" (expt 7 30))", '"1' + "0" * 30 + '"'),
])
def test_format_radix_digits(text: str, value: str) -> None:
    assert run(text) == value


def test_big_integers_below_the_limit_still_compute() -> None:
    assert run("(integer-length (expt 3 200000))") == "316993"
    assert run("(integer-length (* (ash 1 200000) (ash 1 200000)))") == "400001"


def test_big_powers_are_charged_to_the_memory_cap() -> None:
    with pytest.raises(LispMemoryLimit):
        run("(let ((l nil)) (dotimes (i 3000) (push (ash 1 500000) l)) (length l))",
            limits=Limits.within(60, memory_bytes=16 << 20))


@pytest.mark.parametrize("op", ["(+ x i)", "(+ i x)", "(- x i)", "(- i x)", "(- x i 1)", "(1+ x)", "(1- x)"])
def test_compiled_sums_of_big_integers_are_charged_to_the_memory_cap(op: str) -> None:
    with pytest.raises(LispMemoryLimit):
        run(f"(let ((x (ash 1 500000)) (l nil)) (dotimes (i 3000) (push {op} l)) (length l))",
            limits=Limits.within(60, memory_bytes=16 << 20))


def test_compiled_sums_below_the_limit_still_compute() -> None:
    assert run("(let ((x 1)) (dotimes (i 5000) (setq x (+ x x))) (integer-length x))") == "5001"
    assert run("(let ((x (ash 1 62))) (list (- x 1) (1+ (- x)) (1- (- 0 x)) (+ x x)))") == (
        f"({(1 << 62) - 1} {1 - (1 << 62)} {-(1 << 62) - 1} {1 << 63})")


def test_tree_equal_and_sxhash() -> None:
    assert run("(tree-equal '(1 (2 3) . 4) '(1 (2 3) . 4))") == "T"
    assert run("(tree-equal '(1 (2 3)) '(1 (2 4)))") == "NIL"
    assert run("(tree-equal '(\"a\") '(\"a\"))") == "NIL"
    assert run("(tree-equal '(\"a\") '(\"a\") :test #'equal)") == "T"
    assert run("(= (sxhash (list 1 \"ab\" (list 2))) (sxhash (list 1 \"ab\" (list 2))))") == "T"
    assert run("(typep (sxhash 'x) 'fixnum)") == "T"
