"""The domain registry maps defdomain names to files; robots can only name them."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from workstation.errors import SetupError, UnknownDomainError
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
