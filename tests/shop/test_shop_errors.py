"""One exception hierarchy: every error shop defines or raises is a ``ShopError``.

A caller catches the whole package with ``except shop.ShopError`` and still
tells faults apart by type; the CLI turns each into a message and exit status 2.
"""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

import shop
from shop.tasknet import get_top_tasks

PACKAGE = Path(shop.__file__).resolve().parent
#: Builtin exceptions shop may raise itself, and why.
ALLOWED = {"SystemExit": "python -m shop's exit status"}
#: Exceptions that are not errors: the Lisp interpreter's non-local exits, caught by the form that
#: established them (block, catch, format's iteration) and never seen outside ``shop.lisp``.
CONTROL_FLOW = {
    "shop.lisp.runtime.BlockExit": "return-from",
    "shop.lisp.runtime.ThrowExit": "throw",
    "shop.lisp.builtins.formatter._Escape": "format's ~^",
    "shop.lisp.printer._Enough": "a brief print (an error message's value) has written enough",
}
_BUILTIN = {name for name, value in vars(builtins).items()
            if inspect.isclass(value) and issubclass(value, BaseException)}


def test_every_error_shop_defines_is_a_shop_error() -> None:
    outside, seen = [], 0
    for info in pkgutil.walk_packages([str(PACKAGE)], "shop."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for cls in vars(module).values():
            if inspect.isclass(cls) and issubclass(cls, BaseException) and cls.__module__ == info.name:
                seen += 1
                qualified = f"{info.name}.{cls.__qualname__}"
                if not issubclass(cls, shop.ShopError) and qualified not in CONTROL_FLOW:
                    outside.append(qualified)
    assert seen >= 8 and outside == []


def test_shop_raises_only_its_own_errors() -> None:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                name = exc.id if isinstance(exc, ast.Name) else None
                if name in _BUILTIN and name not in ALLOWED:
                    found.append(f"{path.name}:{node.lineno}: raise {name}")
    assert found == []


def test_a_malformed_task_network_is_a_planning_error() -> None:
    with pytest.raises(shop.PlanningError, match=r"expected a task network .* found \(:SOMETIMES"):
        get_top_tasks((":SOMETIMES", (":TASK", "!A")))


def test_an_argument_the_api_does_not_take_is_a_usage_error_and_a_value_error() -> None:
    dom = shop.read_domain("(defdomain d ((:operator (!a) () () ())))")
    prob = shop.read_problems("(defproblem p d () ((!a)))")["P"]
    with pytest.raises(shop.ShopUsageError, match="which must be one of"):
        shop.find_plans(dom, prob, which="best")
    with pytest.raises(ValueError, match="start offset"):
        shop.read_form("(a)", start=9)
