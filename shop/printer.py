"""Print plans exactly as SHOP2's FIND-PLANS prints them."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .plan import Plan
from .terms import format_term

__all__ = ["format_plans_lisp", "format_step", "format_plan_steps", "wrap_sexpr"]


def format_step(step: tuple[Any, ...]) -> str:
    """One step, upper case: ``(!MOVE ROBOT1 NODE1 NODE6)``."""
    return format_term(step)


def format_plans_lisp(plans: Iterable[Plan], *, with_costs: bool = False, width: int | None = 80) -> str:
    """The list of plans exactly as SHOP2 prints it after ``Plans:``.

    Without costs this is the ``:verbose :plans`` form (internal ``!!``
    operators left out); with costs it is the ``:long-plans`` form and the value
    FIND-PLANS returns: every step, each followed by its cost.  Lines are
    filled as SBCL's pretty printer fills them (80 columns, continuation lines
    indented under the first element); ``width=None`` gives one line.
    """
    tree: list[list[str]] = []
    for p in plans:
        items: list[str] = []
        if with_costs:
            for step, cost in zip(p.full_steps, p.costs):
                items.append(format_term(step))
                items.append(format_term(cost))
        else:
            items = [format_term(step) for step in p.steps]
        tree.append(items)
    if not tree:
        return "NIL"
    if width is None:
        return "(" + " ".join("(" + " ".join(items) + ")" if items else "NIL" for items in tree) + ")"
    return _fill_plans(tree, width)


def _fill(items: list[str], col: int, suffix: int, width: int, out: list[str], line: str) -> str:
    """Fill ITEMS (flat strings) into a list opened at column COL; return the open line."""
    line += "("
    first = True
    for i, item in enumerate(items):
        last = i == len(items) - 1
        need = len(item) + ((1 + suffix) if last else 0)
        if first:
            line += item
            first = False
        elif len(line) + 1 + need < width:
            line += " " + item
        else:
            out.append(line)
            line = " " * (col + 1) + item
    return line + ")"


def _fill_plans(tree: list[list[str]], width: int) -> str:
    out: list[str] = []
    line = "("
    for i, items in enumerate(tree):
        last = i == len(tree) - 1
        flat = "(" + " ".join(items) + ")" if items else "NIL"
        if i > 0:
            if len(line) + 1 + len(flat) + (1 if last else 0) < width:
                line += " " + flat
                continue
            out.append(line)
            line = " "
        elif len(line) + len(flat) + (1 if last else 0) < width:
            line += flat
            continue
        if not items:
            line += "NIL"
            continue
        line = _fill(items, len(line), 1 if last else 0, width, out, line)
    out.append(line + ")")
    return "\n".join(out)


def wrap_sexpr(text: str, width: int = 80) -> str:
    """Break TEXT at spaces so that no line is longer than WIDTH (fill style)."""
    out: list[str] = []
    line = ""
    for word in text.split(" "):
        if line and len(line) + 1 + len(word) > width:
            out.append(line)
            line = " " + word
        else:
            line = f"{line} {word}" if line else word
    out.append(line)
    return "\n".join(out)


def format_plan_steps(plan: Plan, *, full: bool = False) -> str:
    steps = plan.full_steps if full else plan.steps
    return "\n".join(format_term(s) for s in steps)
