"""The program reader: the syntax programs use, and errors with file, line and column."""

from __future__ import annotations

from fractions import Fraction

import pytest

from shop.lisp import Character, LispReadError, read_program
from shop.lisp.values import VectorLiteral
from shop.terms import Dotted, LispString, SingleFloat


def read1(text: str) -> object:
    (f,) = read_program(text).forms
    return f


@pytest.mark.parametrize(("text", "value"), [
    ("foo", "FOO"),
    ("nil", ()),
    ("|Mixed Case|", "Mixed Case"),
    ("a\\b", "Ab"),
    (":key", ":KEY"),
    ("cl-user::foo", "FOO"),
    ("shop2:query-current-state", "QUERY-CURRENT-STATE"),
    ("42", 42),
    ("-7", -7),
    ("4/2", 2),
    ("6/4", Fraction(3, 2)),
    ("1.5", SingleFloat(1.5)),
    ("1.5d0", 1.5),
    ("1e3", SingleFloat(1000.0)),
    ("#x1F", 31),
    ("#b101", 5),
    ("#o17", 15),
    ("#36rZZ", 1295),
    ("#\\a", Character("a")),
    ("#\\Space", Character(" ")),
    ("#\\Newline", Character("\n")),
    ("#\\(", Character("(")),
    ('"a\\"b"', LispString('a"b')),
    ("'x", ("QUOTE", "X")),
    ("#'car", ("FUNCTION", "CAR")),
    ("`(a ,b ,@c)", ("QUASIQUOTE", ("A", ("UNQUOTE", "B"), ("UNQUOTE-SPLICING", "C")))),
    ("(a . b)", Dotted(("A",), "B")),
    ("(a . (b c))", ("A", "B", "C")),
    ("#(1 2)", VectorLiteral((1, 2))),
    ("#:uninterned", "UNINTERNED"),
    ("(a #| block |# b ; line\n c)", ("A", "B", "C")),
    ("(#+sbcl yes #-sbcl no #+(and sbcl (not clisp)) both)", ("YES", "BOTH")),
])
def test_reads_program_syntax(text: str, value: object) -> None:
    assert read1(text) == value


def test_every_list_has_its_position() -> None:
    src = read_program("(defun f (x)\n  (let ((y 1))\n    (+ x y)))", "p.lisp")
    (defun,) = src.forms
    body = defun[3]
    assert src.where(defun) == (1, 1)
    assert src.where(body) == (2, 3)
    assert src.where(body[2]) == (3, 5)


@pytest.mark.parametrize(("text", "where", "message"), [
    ("(a (b c)", (1, 1), "never closed"),
    ("(a b))", (1, 6), "without a matching"),
    ('(a "unterminated)', (1, 4), "unterminated string"),
    ("(a\n  #\\bogusname)", (2, 3), "character name"),
    ("(a #| never closed", (1, 4), "unterminated #|"),
    ("(a . )", (1, 4), "after '.'"),
    ("(a . b c)", (1, 8), "expected ')'"),
    ("(x #<unreadable>)", (1, 4), "unsupported reader macro"),
    ("(x 1/0)", (1, 4), "non-zero denominator"),
])
def test_unreadable_text_reports_file_line_and_column(text: str, where: tuple[int, int], message: str) -> None:
    with pytest.raises(LispReadError) as info:
        read_program(text, "bad.lisp")
    assert (info.value.filename, info.value.line, info.value.column) == ("bad.lisp", *where)
    assert message in str(info.value)
