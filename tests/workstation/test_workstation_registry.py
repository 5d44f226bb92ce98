"""The domain registry maps defdomain names to files; robots can only name them."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from workstation.errors import RequestError, SetupError, UnknownDomainError
from workstation.registry import DomainRegistry, domain_names_in

DATA = Path(__file__).parent / "data"


def test_names_come_from_defdomain_forms_not_file_names(tmp_path: Path) -> None:
    (tmp_path / "a.lisp").write_text(
        "; (defdomain commented-out ())\n#| (defdomain in-block ()) |#\n"
        "(in-package :shop2-user)\n(defdomain (Depot :redefine-ok t) ())\n(defdomain second ())\n"
    )
    (tmp_path / "notes.txt").write_text("(defdomain ignored ())")
    registry = DomainRegistry(tmp_path)
    assert registry.names() == ["depot", "second"]
    assert registry.lookup("DEPOT").path == (tmp_path / "a.lisp").resolve()


def test_an_unknown_domain_lists_the_known_ones() -> None:
    registry = DomainRegistry(DATA)
    assert "forklift" in registry.names()
    with pytest.raises(UnknownDomainError, match=r"knows \(.*forklift.*\), found 'warehouse'"):
        registry.lookup("warehouse")


def test_a_domain_added_later_is_found(tmp_path: Path) -> None:
    registry = DomainRegistry(tmp_path)
    assert registry.names() == []
    time.sleep(0.01)
    (tmp_path / "new.lisp").write_text("(defdomain late ())")
    assert registry.lookup("late").name == "late"


def test_a_missing_directory_is_a_setup_error(tmp_path: Path) -> None:
    with pytest.raises(SetupError, match="expected a directory of .lisp domain files"):
        DomainRegistry(tmp_path / "nope")


def test_test_data_domains_are_found() -> None:
    assert domain_names_in(DATA / "forklift.lisp") == ["forklift"]
    assert domain_names_in(DATA / "faults.lisp") == ["faults"]


def test_the_registry_knows_each_domains_tasks_and_their_arities() -> None:
    entry = DomainRegistry(DATA).lookup("forklift")
    assert entry.tasks is not None
    assert entry.tasks.arities("unload") == frozenset({3})
    assert entry.tasks.arities("!move") == frozenset({3})
    assert entry.tasks.arities("deliver") is None
    entry.check_tasks([("unload", "robot1", "block1", "node11"), (":ordered", ("goto", "robot1", "node6"))])
    with pytest.raises(RequestError, match=r"expected task 2 to be a task domain forklift defines .*found deliver"):
        entry.check_tasks([("goto", "robot1", "node6"), ("deliver", "robot1")])
    with pytest.raises(RequestError, match=r"expected task 1 \(goto\) to have 2 arguments .* found 3"):
        entry.check_tasks([(":task", ":immediate", "goto", "robot1", "node6", "node7")])


def test_a_domain_file_edited_in_place_is_read_again(tmp_path: Path) -> None:
    path = tmp_path / "d.lisp"
    path.write_text("(defdomain d ((:operator (!a ?x) () () ())))")
    registry = DomainRegistry(tmp_path)
    assert registry.lookup("d").tasks.arities("!a") == frozenset({1})  # type: ignore[union-attr]
    path.write_text("(defdomain d ((:operator (!a ?x ?y) () () ()) (:operator (!b) () () ())))")
    os.utime(path, ns=(time.time_ns() + 10**9, time.time_ns() + 10**9))  # a different stamp, even on coarse clocks
    entry = registry.lookup("d")
    assert entry.tasks is not None and entry.tasks.arities("!a") == frozenset({2}) and "!b" in entry.tasks.operators
    path.unlink()
    with pytest.raises(UnknownDomainError):
        registry.lookup("d")


def test_a_file_our_reader_cannot_read_is_registered_by_name_without_the_task_check(tmp_path: Path) -> None:
    (tmp_path / "odd.lisp").write_text("(defdomain odd ((:operator (!a) () () ()))\n(defun broken (")
    entry = DomainRegistry(tmp_path).lookup("odd")
    assert entry.tasks is None
    entry.check_tasks([("anything", "at", "all")])  # left to the planner, which reports the file's fault


def test_a_head_with_a_rest_variable_takes_any_number_of_arguments(tmp_path: Path) -> None:
    (tmp_path / "r.lisp").write_text("(defdomain r ((:operator (!a . ?args) () () ())\n"
                                     "  (:method (relay ?x . ?more) () ((!a ?x . ?more)))))")
    entry = DomainRegistry(tmp_path).lookup("r")
    assert entry.tasks is not None and entry.tasks.arities("relay") == frozenset()
    entry.check_tasks([("relay", "a"), ("relay", "a", "b", "c"), ("!a",)])
    with pytest.raises(RequestError, match="found go"):
        entry.check_tasks([("go",)])
