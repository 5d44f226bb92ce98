"""The problem writer accepts only what cannot change the meaning of the Lisp file."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from clamr.symbols import MAX_SYMBOL_CHARS
from workstation.errors import LimitError, RequestError
from workstation.problem import NUMBER_PATTERN, Limits, make_plan_request, render_problem, write_problem
from workstation.shop2_output import read_forms as read_all

STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
         ("at", "robot1", "node1")]
TASKS = [("unload", "robot1", "block1", "node11")]


def test_the_papers_problem_is_written_as_figure_7() -> None:
    request = make_plan_request("forklift", "example", STATE, TASKS)
    forms = read_all(render_problem(request))
    assert forms == [
        ("defproblem", "example", "forklift",
         (("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
          ("at", "robot1", "node1")),
         (("unload", "robot1", "block1", "node11"),)),
    ]


def test_numbers_nested_facts_and_task_keywords_are_kept() -> None:
    request = make_plan_request(
        "depot", "pfile1", [("capacity", "truck0", 10), ("goal", ("on", "a", "b")), ("speed", "t", -2.5)],
        [(":unordered", ("!drive", "truck0", "depot0"), (":task", ":immediate", "lift", "a"))],
    )
    (form,) = read_all(render_problem(request))
    assert form[3] == (("capacity", "truck0", 10), ("goal", ("on", "a", "b")), ("speed", "t", -2.5))
    # A single (:unordered ...) task list is written as the whole task list, as SHOP2 files do.
    assert form[4] == (":unordered", ("!drive", "truck0", "depot0"), (":task", ":immediate", "lift", "a"))


def test_a_whole_task_list_may_be_given_as_unordered() -> None:
    request = make_plan_request("d", "p", [], [":unordered", ("a",), ("b",)])
    (form,) = read_all(render_problem(request))
    assert form[4] == (":unordered", ("a",), ("b",))


@pytest.mark.parametrize(
    "bad",
    [
        "#.(run-program \"rm\")", "cl-user::foo", "sb-ext:quit", "|weird symbol|", "a'b", "a\"b", "a;b",
        "a b", "a(b", "a)b", "a`b", "a,b", "a\\b", "?var", "1abc", "", "x" * (MAX_SYMBOL_CHARS + 1), "a\nb", "é",
        "x.y", ".",  # the one symbol rule (clamr.symbols) has no '.'; its longest name is MAX_SYMBOL_CHARS
    ],
)
def test_anything_the_lisp_reader_would_treat_specially_is_refused(bad: str) -> None:
    with pytest.raises(RequestError, match="expected .*symbol"):
        make_plan_request("forklift", "example", [("at", "robot1", bad)], TASKS)
    with pytest.raises(RequestError):
        make_plan_request("forklift", "example", STATE, [("unload", bad)])
    with pytest.raises(RequestError):
        make_plan_request(bad, "example", STATE, TASKS)


def test_unknown_keywords_and_wrong_shapes_are_refused() -> None:
    with pytest.raises(RequestError, match="symbol"):
        make_plan_request("d", "p", [("at", ":eval", "x")], TASKS)
    with pytest.raises(RequestError, match="non-empty list"):
        make_plan_request("d", "p", ["at"], TASKS)
    with pytest.raises(RequestError, match="at least one task"):
        make_plan_request("d", "p", STATE, [])
    with pytest.raises(RequestError, match="task name"):
        make_plan_request("d", "p", STATE, [(1, 2)])
    with pytest.raises(RequestError, match=":state to be a list"):
        make_plan_request("d", "p", "at robot1 node1", TASKS)


def test_sizes_are_capped() -> None:
    limits = Limits(max_facts=3, max_tasks=1, max_atoms=20, max_depth=2)
    with pytest.raises(LimitError, match="at most 3 facts"):
        make_plan_request("d", "p", STATE, TASKS, limits)
    with pytest.raises(LimitError, match="at most 1 tasks"):
        make_plan_request("d", "p", STATE[:1], TASKS * 2, limits)
    with pytest.raises(LimitError, match="nested at most 2"):
        make_plan_request("d", "p", [("g", ("a", ("b", ("c", "d"))))], TASKS, limits)
    with pytest.raises(LimitError, match="at most 20 atoms"):
        make_plan_request("d", "p", [("f",) + ("x",) * 30], TASKS, limits)


def test_write_problem_names_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    request = make_plan_request("forklift", "example", STATE, TASKS)
    path = write_problem(request, tmp_path, "000001-robot1-r1-7")
    assert path == tmp_path / "000001-robot1-r1-7.lisp"
    assert read_all(path.read_text())[0][:3] == ("defproblem", "example", "forklift")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["000001-robot1-r1-7.lisp"]
    with pytest.raises(RequestError, match="plain file name"):
        write_problem(request, tmp_path, "../escape")


_atoms = st.one_of(
    st.from_regex(r"[A-Za-z][A-Za-z0-9_\-]{0,10}", fullmatch=True),
    st.integers(-10**6, 10**6),
)
_terms = st.recursive(_atoms, lambda inner: st.tuples(inner, inner) | st.tuples(inner), max_leaves=8)


@given(
    # NIL and T may not name a predicate (test_lisp_constants_may_not_name_things).
    facts=st.lists(st.tuples(st.from_regex(r"[a-z][a-z0-9-]{0,8}", fullmatch=True)
                             .filter(lambda p: p not in ("t", "nil")),
                             _terms), max_size=6),
    args=st.lists(_atoms, max_size=4),
)
def test_any_accepted_request_reads_back_as_exactly_one_defproblem_with_the_same_data(facts: list, args: list) -> None:
    request = make_plan_request("dom", "prob", facts, [("task",) + tuple(args)])
    forms = read_all(render_problem(request))
    assert len(forms) == 1
    assert forms[0][3] == tuple(_canonical(f) for f in facts)
    assert forms[0][4] == (("task",) + tuple(_canonical(a) for a in args),)


def _canonical(value: object) -> object:
    if isinstance(value, tuple):
        return tuple(_canonical(v) for v in value)
    return value


@given(st.text(min_size=1, max_size=12))
def test_arbitrary_text_is_either_refused_or_a_plain_symbol(text: str) -> None:
    try:
        request = make_plan_request("dom", "prob", [("p", text)], [("carry",)])
    except RequestError:
        return
    (form,) = read_all(render_problem(request))
    assert form[3] == (("p", _number_or(text)),)


def _number_or(text: str) -> object:
    if not NUMBER_PATTERN.match(text):
        return text  # e.g. 'A0', 'NaN' and 'inf' are symbols to Lisp
    return float(text) if "." in text else int(text)


@pytest.mark.parametrize("digits", ["\u0661\u0662", "\uff11", "\u0967"])
def test_non_ascii_digits_are_refused_not_written(tmp_path: Path, digits: str) -> None:
    with pytest.raises(RequestError):
        request = make_plan_request("dom", "prob", [("weight", "box1", digits)], [("carry", "box1")])
        write_problem(request, tmp_path, "digits")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("constant", ["nil", "NIL", "t", "T"])
def test_lisp_constants_may_not_name_things_but_may_be_arguments(constant: str) -> None:
    for domain, problem, facts, tasks in [
        (constant, "prob", [], [("carry",)]),
        ("dom", constant, [], [("carry",)]),
        ("dom", "prob", [(constant, "a")], [("carry",)]),
        ("dom", "prob", [], [(constant, "a")]),
    ]:
        with pytest.raises(RequestError, match="Lisp reads as a constant"):
            make_plan_request(domain, problem, facts, tasks)
    request = make_plan_request("dom", "prob", [("holding", "robot1", constant)], [("carry", constant)])
    assert request.state == (("holding", "robot1", constant),)
