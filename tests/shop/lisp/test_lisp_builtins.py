"""The builtin functions, by family; the expected values are what SBCL 2.2.9 prints."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from lisp_run import run

from shop.lisp import LispMemoryLimit, LispRuntimeError

# (expression, what SBCL prints for it): strings and characters, format, printing,
# arrays, hash tables (with SBCL's order after remhash), equality, lists, sequences,
# numbers, types, streams.  Recorded from SBCL by tests/shop/lisp/lisp_oracle.py.
SBCL_PRINTS = [tuple(case) for case in json.loads(
    (Path(__file__).parent / "data" / "builtins_sbcl.json").read_text(encoding="utf-8"))["cases"]]


@pytest.mark.parametrize(("text", "expected"), SBCL_PRINTS)
def test_builtin_prints_what_sbcl_prints(text: str, expected: str) -> None:
    assert run(text) == expected


def test_format_fresh_line_and_newline_directives() -> None:
    assert run('(format nil "a~&b~&")') == '"a\nb\n"'
    assert run('(format nil "~a~%~a" 1 2)') == '"1\n2"'
    assert run('(format nil "x~\n   y")') == '"xy"'


ERRORS = [
    ("(/ 1 0)", "division by zero"),
    ("(floor 1 0)", "division by zero"),
    ("(sqrt -1)", "outside the real domain"),
    ("(log 0)", "no real logarithm"),
    ("(* 1e30 1e30)", "floating-point overflow"),
    ("(float (expt 10 50))", "too large to be represented as a single-float"),
    ("(gethash 1 '(a))", "gethash: expected a hash table"),
    ("(aref (make-array 2) 5)", "out of bounds"),
    ("(char \"abc\" 9)", "out of bounds"),
    ("(nth -1 '(1))", "non-negative integer"),
    ("(length '(1 . 2))", "proper list"),
    ("(make-hash-table :test 'string=)", "expected a :test of EQ, EQL, EQUAL or EQUALP"),
    ("(format nil \"~a ~a\" 1)", "not enough arguments"),
    ("(member 1 '(1) :bogus 2)", "unknown keyword argument :BOGUS"),
    ("(funcall 'no-such-fn)", "the function NO-SUCH-FN is undefined"),
    ("(funcall 3)", "expected a function"),
    ("(elt '(1 2) 5)", "out of bounds"),
]


@pytest.mark.parametrize(("text", "message"), ERRORS)
def test_builtin_errors_say_what_was_expected(text: str, message: str) -> None:
    with pytest.raises(LispRuntimeError) as info:
        run(text)
    assert message in str(info.value)


def test_huge_integers_are_refused_before_they_are_computed() -> None:
    with pytest.raises(LispMemoryLimit):
        run("(expt 7 100000000)")
    with pytest.raises(LispMemoryLimit):
        run("(ash 1 100000000)")
    with pytest.raises(LispMemoryLimit):
        run("(let ((x (expt 2 4000000))) (* x x x))")
