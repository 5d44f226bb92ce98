"""Every option and argument of every command says what it is for in ``--help``."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator

import pytest

from clamr.cli import _parser as clamr_parser
from robot.cli import build_parser as robot_parser
from robot.demo import build_parser as demo_parser
from shop.cli import _parser as shop_parser
from workstation.cli import build_parser as workstation_parser

PARSERS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "shop": shop_parser,
    "workstation": workstation_parser,
    "robot": robot_parser,
    "clamr": clamr_parser,
    "forklift-demo": demo_parser,
}


def actions(parser: argparse.ArgumentParser, prog: str) -> Iterator[tuple[str, argparse.Action]]:
    """(where, action) for every action of ``parser`` and of its sub-commands."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helped = {choice.dest for choice in action._choices_actions if choice.help}
            for name, sub in action.choices.items():
                assert name in helped, f"{prog} {name}: the sub-command has no help text"
                yield from actions(sub, f"{prog} {name}")
        else:
            yield prog, action


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_every_option_has_a_help_text(name: str) -> None:
    found = list(actions(PARSERS[name](), name))
    assert len(found) > 2, "expected a parser with options to check"
    bare = [f"{where} {'/'.join(a.option_strings) or a.dest}" for where, a in found
            if not a.help or a.help == argparse.SUPPRESS]
    assert bare == [], f"options without a help text: {bare}"
