"""The Lisp reader: data as SHOP2 files write it, and errors with positions."""

from __future__ import annotations

from fractions import Fraction

import pytest

from shop import LispString, ShopSyntaxError, SingleFloat, format_term, parse_sexpr, read_form
from shop.reader import read_all
from shop.terms import Dotted


def test_symbols_are_case_folded_and_nil_is_the_empty_list() -> None:
    assert parse_sexpr("(Move ?Robot nil NIL)") == ("MOVE", "?ROBOT", (), ())


def test_numbers_integers_ratios_single_and_double_floats() -> None:
    form = parse_sexpr("(1 -7 3/4 2.5 .1 1e3 1d0 4/2 -6/3 6/4)")
    assert form[:3] == (1, -7, Fraction(3, 4))
    assert type(form[3]) is SingleFloat and form[3] == 2.5
    assert type(form[4]) is SingleFloat and repr(form[4]) == "0.1"
    assert type(form[5]) is SingleFloat and form[5] == 1000.0
    assert type(form[6]) is float
    assert form[7] == 2 and type(form[7]) is int  # Lisp reads 4/2 as the integer 2
    assert form[8] == -2 and type(form[8]) is int
    assert form[9] == Fraction(3, 2)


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
        ("(a\n  (b 1/0))", 2, 6, "non-zero denominator, found 1/0"),
    ],
)
def test_reader_errors_say_where_and_what(text: str, line: int, column: int, words: str) -> None:
    with pytest.raises(ShopSyntaxError) as info:
        read_all(text, "bad.lisp")
    err = info.value
    assert (err.filename, err.line, err.column) == ("bad.lisp", line, column)
    assert words in str(err)
    assert str(err).startswith(f"bad.lisp:{line}:{column}:")


def test_read_form_reads_one_form_at_an_offset_and_says_where_it_ends() -> None:
    text = "Totals: 1 2\nPlans:\n((!Move r1 n1) (!go b))\nrest of the log: #<junk (("
    start = text.index("Plans:") + len("Plans:")
    form, end = read_form(text, start, "stdout")
    assert form == (("!MOVE", "R1", "N1"), ("!GO", "B"))
    assert text[end:] == "\nrest of the log: #<junk (("  # the rest is never read
    assert read_form(text, end + 1) == ("REST", end + 5)  # a symbol ends at the blank


def test_read_form_reads_like_read_all_by_default() -> None:
    text = "; head\n(x nil 2.5 1d0 3/4 \"s\" 'q #+sbcl y #-sbcl z)  (second)"
    form, end = read_form(text)
    assert form == read_all(text).forms[0]
    assert type(form[2]) is SingleFloat and type(form[3]) is float and type(form[5]) is LispString
    assert read_form(text, end)[0] == ("SECOND",)


def test_read_form_can_keep_symbols_as_written_and_read_double_floats() -> None:
    form, _ = read_form("(Move ?r nil NIL :Kw |a b| 4.0200005 1e3 1f0 7)", upcase=False, float_format="double")
    assert form[:6] == ("Move", "?r", "nil", "NIL", ":Kw", "a b")
    assert type(form[6]) is float and form[6] == 4.0200005  # no rounding to 32 bits
    assert type(form[7]) is float and type(form[8]) is SingleFloat and form[9] == 7


def test_read_form_gives_eof_after_the_last_form_or_raises_with_a_position() -> None:
    text = "(a) ; done\n  "
    form, end = read_form(text)
    assert read_form(text, end, eof=None) == (None, len(text))
    with pytest.raises(ShopSyntaxError) as info:
        read_form(text, end, "f.lisp")
    assert (info.value.line, info.value.column) == (2, 3)
    assert "expected a form, found end of input" in str(info.value)
    with pytest.raises(ValueError, match="start offset"):
        read_form(text, len(text) + 1)


@pytest.mark.parametrize(
    "text, line, column, words",
    [
        ("Plans:\n(((!A) 1.0 (oops\n", 2, 12, "expected ) to close this list"),
        ("Plans:\n  )", 2, 3, "without a matching"),
        ('Plans:\n("oops', 2, 2, "unterminated string"),
        ("Plans:\n'", 2, 1, "quote at end of input"),
    ],
)
def test_read_form_errors_count_lines_and_columns_in_the_whole_text(
        text: str, line: int, column: int, words: str) -> None:
    with pytest.raises(ShopSyntaxError) as info:
        read_form(text, len("Plans:"), "stdout")
    assert (info.value.filename, info.value.line, info.value.column) == ("stdout", line, column)
    assert words in str(info.value)


@pytest.mark.parametrize("text, forms", [
    ("#+64-bit (a) #-ieee-floating-point (b) #+(and sbcl (not allegro)) (c)", [("A",), ("C",)]),
    ("#| outer #| inner |# still outer |# (d) ; done", [("D",)]),
    ("(#'f \"s;t\" `(,x ,@y))",
     [(("FUNCTION", "F"), "s;t", ("QUASIQUOTE", (("UNQUOTE", "X"), ("UNQUOTE-SPLICING", "Y"))))]),
])
def test_the_data_and_program_readers_share_one_tokenizer(text: str, forms: list[object]) -> None:
    # shop.tokens: the same comments, strings, quotes and feature tests in both readers
    from shop.lisp import read_program

    assert read_all(text).forms == forms
    assert read_program(text).forms == forms


@pytest.mark.parametrize("reader", ["data", "program"])
def test_an_unterminated_block_comment_is_reported_by_both_readers(reader: str) -> None:
    from shop.lisp import LispReadError, read_program

    text = "(a)\n  #| open #| nested |# never closed"
    with pytest.raises((ShopSyntaxError, LispReadError)) as info:
        read_all(text, "bad.lisp") if reader == "data" else read_program(text, "bad.lisp")
    assert "unterminated #| comment" in str(info.value)
    assert (info.value.line, info.value.column) == (2, 3)
