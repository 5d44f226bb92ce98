"""Bad domains and problems are typed errors with file, line and column."""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_dirs import PAPER, missing

import shop
from shop import ShopDomainError, ShopSyntaxError

FIG6 = PAPER / "fig6-domain-as-printed.lisp"

needs_paper = pytest.mark.skipif(not FIG6.exists(), reason=missing("the paper's figures", FIG6))


@needs_paper
def test_fig6_as_printed_is_rejected_with_position() -> None:
    with pytest.raises(ShopSyntaxError) as info:
        shop.read_domain(FIG6)
    err = info.value
    assert err.filename == str(FIG6)
    assert (err.line, err.column) == (6, 3)  # the !pickup item swallows what follows
    assert "unbalanced parentheses" in str(err)


def _fig6_with_parens_fixed() -> str:
    text = FIG6.read_text()
    text = text.replace("(and (holding ?robot nothing) (blockloc ?block ?shelf)\n",
                        "(and (holding ?robot nothing) (blockloc ?block ?shelf))\n")
    text = text.replace("(and (holding ?robot ?block) (free ?shelf)\n",
                        "(and (holding ?robot ?block) (free ?shelf))\n")
    return text


def _domain_error(path: Path, text: str) -> ShopDomainError:
    """The error reading TEXT as the domain file PATH raises (the test fails if it reads)."""
    path.write_text(text)
    with pytest.raises(ShopDomainError) as info:
        shop.read_domain(path)
    return info.value


@needs_paper
def test_fig6_each_remaining_fault_is_reported_in_turn(tmp_path: Path) -> None:
    path = tmp_path / "fig6.lisp"
    text = _fig6_with_parens_fixed()
    err = _domain_error(path, text)
    assert "must start with '!'" in str(err) and "MOVE" in str(err)
    assert (err.line, err.column) == (2, 14)

    text = text.replace("(:operator (move ", "(:operator (!move ")
    err = _domain_error(path, text)
    assert "PICKUP" in str(err) and "did you mean the operator !PICKUP" in str(err)
    assert (err.line, err.column) == (18, 6)

    text = text.replace("((pickup ?robot ?block)", "((!pickup ?robot ?block)")
    err = _domain_error(path, text)
    assert "!DROP" in str(err) and "no :operator defines" in str(err)
    assert (err.line, err.column) == (20, 7)


def test_operator_called_with_wrong_arity(tmp_path: Path) -> None:
    path = tmp_path / "d.lisp"
    err = _domain_error(path, "(defdomain d (\n (:operator (!go ?a ?b) () () ())\n"
                              " (:method (m ?x)\n   ()\n   ((!go ?x)))))")
    assert "with 1 arguments; it takes 2" in str(err)
    assert (err.filename, err.line, err.column) == (str(path), 5, 5)


def test_unbound_variable_in_add_list(tmp_path: Path) -> None:
    text = "(defdomain d (\n (:operator (!go ?a)\n  ((at ?a))\n  ()\n  ((at ?b)))))"
    with pytest.raises(ShopDomainError) as info:
        shop.read_domain(text)
    assert "?B" in str(info.value) and "add list" in str(info.value)
    assert (info.value.line, info.value.column) == (5, 4)


def test_method_calling_undefined_task() -> None:
    with pytest.raises(ShopDomainError) as info:
        shop.read_domain("(defdomain d ((:method (m) () ((nowhere)))))")
    assert "NOWHERE" in str(info.value) and info.value.line == 1


def test_unchecked_loading_defers_errors_to_planning_like_shop2() -> None:
    dom = shop.read_domain("(defdomain d ((:method (m) () ((nowhere)))))", check=False)
    prob = shop.read_problems("(defproblem p d () ((m)))")["P"]
    with pytest.raises(shop.PlanningError, match="No method for task NOWHERE"):
        shop.find_plans(dom, prob)


@pytest.mark.parametrize(
    "text, words",
    [
        ("(defdomain d ((:operator (!a) ())))", "expected (:operator head"),
        ("(defdomain d ((:frobnicate x)))", "expected :operator, :method or :-"),
        ("(defdomain d ((:method (m) () )))", "needs a precondition and a task list"),
        ("(defdomain d)", "defdomain takes a name"),
        ("(defdomain d ((:operator (!a) () () ()) (:operator (!a) () () ())))", "more than one operator"),
    ],
)
def test_malformed_domain_items(text: str, words: str) -> None:
    with pytest.raises(ShopDomainError) as info:
        shop.read_domain(text)
    assert words in str(info.value)
    assert info.value.line == 1


def test_malformed_problems() -> None:
    with pytest.raises(ShopDomainError, match="defproblem takes"):
        shop.read_problems("(defproblem p)")
    with pytest.raises(ShopDomainError, match="state fact must be a list"):
        shop.read_problems("(defproblem p d (x) ((m)))")


def test_missing_file_is_a_syntax_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(ShopSyntaxError, match="cannot read file"):
        shop.read_domain(tmp_path / "absent.lisp")
