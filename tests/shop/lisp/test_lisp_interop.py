"""What the planner sees: evaluate with bindings, SHOP2's API, terms, runs, overrides, the trace."""

from __future__ import annotations

import threading

import pytest
from lisp_run import form, interpreter

from shop.lisp import HashTable, LispProgram, LispRuntimeError, PlannerView, from_term, to_term
from shop.lisp.values import Cons
from shop.reader import read_all
from shop.terms import Dotted, LispString, SingleFloat

HELPERS = """
(defparameter *calls* 0)
(defun edges-from (node)
  (incf *calls*)
  (loop for (nil from to weight) in (query-current-state 'edge)
        when (eq from node) collect (list to weight)))
(defun table-of (pairs)
  (let ((h (make-hash-table)))
    (dolist (p pairs h) (setf (gethash (first p) h) (second p)))))
"""

STATE = [("EDGE", "A", "B", 3), ("AT", "R1", "A"), ("EDGE", "A", "C", 1), ("EDGE", "B", "C", 1)]


def _view() -> PlannerView:
    return PlannerView(atoms_for=lambda p: [a for a in STATE if a[0] == p], all_atoms=lambda: list(STATE),
                       plan=lambda: [("!MOVE", "R1", "A", "B"), ("!!INOP",), ("!PICK", "R1", "X")],
                       tasks=lambda: (("DELIVER", "X"),))


@pytest.mark.parametrize(("text", "bindings", "expected"), [
    ("(+ ?x 1)", {"?X": 41}, 42),
    ("(* ?x 1.5)", {"?X": 2}, SingleFloat(3.0)),
    ("(car '?l)", {"?L": ("A", "B")}, "A"),
    ("(length ?l)", {"?L": ("LIST", 1, 2, 3)}, 3),
    ("(eq '?x 'box7)", {"?X": "BOX7"}, "T"),
    ("(list '?x \"s\" ?n)", {"?X": ("P", "Q"), "?N": LispString("n")}, (("P", "Q"), LispString("s"),
                                                                        LispString("n"))),
    ("'(at ?r ?where)", {"?R": "R1", "?WHERE": "L2"}, ("AT", "R1", "L2")),
    ("(let ((x ?v)) (* x x))", {"?V": 7}, 49),
    ("(?f 1 2)", {"?F": "MAX"}, 2),
    ("?k", {"?K": ":KEY"}, ":KEY"),
])
def test_evaluate_substitutes_bindings_as_shop2_does(text: str, bindings: dict, expected: object) -> None:
    run_ = interpreter(HELPERS, view=_view())
    assert run_.evaluate(form(text), bindings) == expected


def test_a_bound_symbol_is_read_as_a_variable_and_a_bound_list_as_a_form() -> None:
    run_ = interpreter("(defparameter *limit* 10)")
    assert run_.evaluate(form("(+ ?x 1)"), {"?X": "*LIMIT*"}) == 11
    with pytest.raises(LispRuntimeError) as info:
        run_.evaluate(form("(eq ?x 'box7)"), {"?X": "BOX7"})
    assert "BOX7 is unbound" in str(info.value)
    with pytest.raises(LispRuntimeError):
        run_.evaluate(form("(car ?l)"), {"?L": ("A", "B")})
    with pytest.raises(LispRuntimeError) as info2:
        run_.evaluate(form("(+ ?y 1)"), {})
    assert "?Y is unbound" in str(info2.value)


def test_query_current_state_reads_the_planner_view() -> None:
    run_ = interpreter(HELPERS, view=_view())
    assert run_.evaluate(form("(edges-from 'a)")) == (("B", 3), ("C", 1))
    assert run_.evaluate(form("(length (query-current-state 'at))")) == 1
    assert run_.value("*calls*") == 1


def test_the_view_can_change_for_each_evaluation() -> None:
    run_ = interpreter(HELPERS)
    other = PlannerView(atoms_for=lambda p: [("EDGE", "Z", "Y", 9)] if p == "EDGE" else [])
    assert run_.evaluate(form("(edges-from 'z)"), view=other) == (("Y", 9),)
    with pytest.raises(LispRuntimeError) as info:
        run_.evaluate(form("(edges-from 'z)"))
    assert "no planner state" in str(info.value)


def test_hash_tables_and_arrays_pass_through_the_planner_unchanged() -> None:
    run_ = interpreter(HELPERS)
    table = run_.evaluate(form("(table-of '((a 1) (b 2)))"))
    assert isinstance(table, HashTable)
    assert run_.evaluate(form("(gethash 'b ?h)"), {"?H": table}) == 2
    assert run_.evaluate(form("(progn (setf (gethash 'c ?h) 3) (hash-table-count ?h))"), {"?H": table}) == 3
    vector = run_.evaluate(form("(vector 1 2)"))
    assert run_.evaluate(form("(aref ?v 1)"), {"?V": vector}) == 2


def test_values_convert_between_terms_and_conses() -> None:
    term = ("A", (1, 2), Dotted(("X",), "Y"), (), LispString("s"))
    value = from_term(term)
    assert isinstance(value, Cons) and to_term(value) == term
    assert from_term(True) == "T" and from_term(False) == ()


def test_each_run_starts_from_the_values_its_files_define() -> None:
    program = LispProgram()
    program.load_text("(defparameter *count* 0)\n(defun bump () (incf *count*))\n"
                      "(defparameter *order* '(3 1 2))\n(defun sorted () (sort *order* #'<))\n", "state.lisp")
    first = program.interpreter()
    assert [first.evaluate(form("(bump)")) for _ in range(3)] == [1, 2, 3]
    assert first.evaluate(form("(sorted)")) == (1, 2, 3)
    second = program.interpreter()
    assert second.evaluate(form("(bump)")) == 1
    assert second.value("*order*") == (3, 1, 2)


def test_a_python_override_wins_over_the_defun_and_sees_terms() -> None:
    program = LispProgram()
    program.load_text("(defun test-compare (a b) (< (car a) (car b)))\n"
                      "(defun sorted (l) (sort (copy-list l) #'test-compare))\n", "sort.lisp")
    seen = []

    def compare(a: object, b: object) -> bool:
        seen.append((a, b))
        return a[1] > b[1]  # type: ignore[index]

    program.register_function("test-compare", compare)
    run_ = program.interpreter()
    assert run_.evaluate(form("(sorted '((1 a 5) (2 b 9)))")) == ((2, "B", 9), (1, "A", 5))
    assert seen and all(type(a) is tuple for a, _ in seen)
    run_.register_function("TEST-COMPARE", lambda a, b: a[0] < b[0])
    assert run_.evaluate(form("(sorted '((2 b 9) (1 a 5)))")) == ((1, "A", 5), (2, "B", 9))


def test_call_and_value_take_and_give_terms() -> None:
    run_ = interpreter("(defun pair (a b) (cons a b))\n(defparameter *xs* (list 1 2))")
    assert run_.call("pair", ("X",), ("Y", "Z")) == (("X",), "Y", "Z")
    assert run_.value("*xs*") == (1, 2)


def test_output_goes_to_the_trace_never_into_the_value() -> None:
    out: list[str] = []
    run_ = interpreter("(defun chatty (x) (format t \"~&x=~a~%\" x) (print x) (princ \"!\") (terpri) "
                       "(format nil \"quiet ~a\" x))", trace=out.append, view=_view())
    assert run_.evaluate(form("(chatty 1)")) == LispString("quiet 1")
    assert "".join(out) == "x=1\n\n1 !\n"
    out.clear()
    assert run_.evaluate(form("(print-current-plan)")) == "T"
    assert "".join(out) == "1: (!MOVE R1 A B)\n2: (!PICK R1 X)\n"
    out.clear()
    run_.evaluate(form("(print-current-state)"))
    assert "(EDGE A B 3)" in "".join(out)
    out.clear()
    run_.evaluate(form("(print-current-tasks)"))
    assert "".join(out) == "\n((DELIVER X))\n"


def test_a_planner_form_is_compiled_once() -> None:
    program = LispProgram()
    program.load_text("(defun sq (x) (* x x))", "sq.lisp")
    run_ = program.interpreter()
    f = form("(sq ?n)")
    before = len(program.chunks)
    assert [run_.evaluate(f, {"?N": n}) for n in range(5)] == [0, 1, 4, 9, 16]
    assert len(program.chunks) == before + 1


def test_forms_read_by_the_planners_reader_compile_with_their_positions() -> None:
    source = read_all("(defdomain d ())\n(defun helper (x)\n  (car x))\n", "domain.lisp")
    program = LispProgram()
    program.load_forms([f for f in source.forms if f[0] == "DEFUN"], source)
    run_ = program.interpreter()
    with pytest.raises(LispRuntimeError) as info:
        run_.evaluate(("HELPER", 5))
    assert info.value.where == ("domain.lisp", 3, 3)


def test_runs_of_one_program_in_two_threads_compile_new_forms_safely() -> None:
    program = LispProgram()
    program.load_text("(defun tag (x) (list 'tagged x))", "tags.lisp")
    results: dict[int, list[object]] = {}

    def work(k: int) -> None:
        run_ = program.interpreter()
        results[k] = [run_.evaluate(form(f"(tag (+ ?x {k * 1000 + n}))"), {"?X": 1}) for n in range(150)]

    workers = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
    for k in range(2):
        assert results[k] == [("TAGGED", k * 1000 + n + 1) for n in range(150)]
