"""The Lisp reader: data as SHOP2 files write it, and errors with positions."""

from __future__ import annotations

from fractions import Fraction

import pytest

from shop import LispString, ShopSyntaxError, SingleFloat, format_term, parse_sexpr
from shop.reader import read_all
from shop.terms import Dotted


def test_symbols_are_case_folded_and_nil_is_the_empty_list() -> None:
    assert parse_sexpr("(Move ?Robot nil NIL)") == ("MOVE", "?ROBOT", (), ())


def test_numbers_integers_ratios_single_and_double_floats() -> None:
    form = parse_sexpr("(1 -7 3/4 2.5 .1 1e3 1d0 4/2)")
    assert form[:3] == (1, -7, Fraction(3, 4))
    assert type(form[3]) is SingleFloat and form[3] == 2.5
    assert type(form[4]) is SingleFloat and repr(form[4]) == "0.1"
    assert type(form[5]) is SingleFloat and form[5] == 1000.0
    assert type(form[6]) is float
    assert form[7] == 2


def test_strings_keywords_quote_function_and_package_prefixes() -> None:
    form = parse_sexpr("(\"a \\\"b\\\"\" :Ordered 'x #'< shop2::foo)")
    assert form[0] == LispString('a "b"') and type(form[0]) is LispString
    assert form[1:] == (":ORDERED", ("QUOTE", "X"), ("FUNCTION", "<"), "FOO")


def test_dotted_pairs() -> None:
    d = parse_sexpr("(?goal . ?goals)")
    assert isinstance(d, Dotted) and d.items == ("?GOAL",) and d.tail == "?GOALS"
    assert parse_sexpr("(a . (b c))") == ("A", "B", "C")
    assert format_term(d) == "(?GOAL . ?GOALS)"


def test_comments_line_and_nested_block() -> None:
    src = read_all("; a comment\n(a #| block #| nested |# still |# b) ; end\n(c)")
    assert src.forms == [("A", "B"), ("C",)]


def test_feature_expressions_keep_sbcl_forms_only() -> None:
    assert parse_sexpr("(x #+allegro (bad) #-allegro (good) #+sbcl y)") == ("X", ("GOOD",), "Y")


def test_positions_of_lists_are_recorded() -> None:
    src = read_all("\n  (a\n   (b c))", "f.lisp")
    inner = src.forms[0][1]
    assert src.where(inner) == (3, 4)
    assert src.form_positions == [(2, 3)]


@pytest.mark.parametrize(
    "text, line, column, words",
    [
        ("(a (b c)", 1, 1, "never closed"),
        ("(a))", 1, 4, "without a matching"),
        ('(a "oops)', 1, 4, "unterminated string"),
        ("(a #| never", 1, 4, "unterminated #|"),
        ("(a . )", 1, 6, "after '.'"),
    ],
)
def test_reader_errors_say_where_and_what(text: str, line: int, column: int, words: str) -> None:
    with pytest.raises(ShopSyntaxError) as info:
        read_all(text, "bad.lisp")
    err = info.value
    assert (err.filename, err.line, err.column) == ("bad.lisp", line, column)
    assert words in str(err)
    assert str(err).startswith(f"bad.lisp:{line}:{column}:")
