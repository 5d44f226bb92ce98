"""Plan trees for people: a rich tree in the terminal, DOT for Graphviz, JSON for programs.

Each form shows which method and branch reduced which task, down to the
plan steps (numbered as in the plan).  DOT is written by hand (a plain
text format; no Graphviz is needed to produce it, only to draw it).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.text import Text
from rich.tree import Tree

from .plan import Plan, TreeNode
from .terms import format_term

__all__ = ["TREE_FORMATS", "tree_text", "tree_dot", "tree_json", "print_trees"]

TREE_FORMATS = ("text", "dot", "json")


def _label(node: TreeNode) -> Text:
    if node.step is not None:
        number = "" if node.step_index is None else f"{node.step_index + 1}. "
        return Text.assemble((number, "dim"), (format_term(node.step), "bold green"))
    how = f"  {node.method} / {node.branch}" if node.method is not None else "  (not reduced)"
    return Text.assemble((format_term(node.task), "bold"), (how, "cyan"))


def tree_text(roots: Sequence[TreeNode], title: str = "plan") -> Tree:
    """The plan tree as a :class:`rich.tree.Tree` (printed by a rich console)."""
    top = Tree(Text(title, "bold magenta"))

    def add(parent: Tree, node: TreeNode) -> None:
        branch = parent.add(_label(node))
        for child in node.children:
            add(branch, child)

    for root in roots:
        add(top, root)
    return top


def _quote(*lines: str) -> str:
    """A DOT string of LINES (joined by DOT's centred line break ``\\n``)."""
    return '"' + "\\n".join(t.replace("\\", "\\\\").replace('"', '\\"') for t in lines) + '"'


def tree_dot(roots: Sequence[TreeNode], name: str = "plan") -> str:
    """The plan tree as a Graphviz digraph: tasks as boxes labelled with their method and
    branch, plan steps as green ellipses numbered in plan order."""
    lines = [f"digraph {_quote(name)} {{", "  rankdir=TB; ordering=out;",
             '  node [fontname="Helvetica", fontsize=11];', '  edge [color="#555555"];']
    counter = 0

    def add(node: TreeNode) -> str:
        nonlocal counter
        ident = f"n{counter}"
        counter += 1
        if node.step is not None:
            number = "" if node.step_index is None else f"{node.step_index + 1}. "
            lines.append(f"  {ident} [shape=ellipse, style=filled, fillcolor=\"#d9f2d9\", "
                         f"label={_quote(number + format_term(node.step))}];")
        else:
            how = f"{node.method} / {node.branch}" if node.method is not None else "not reduced"
            lines.append(f"  {ident} [shape=box, style=rounded, "
                         f"label={_quote(format_term(node.task), how)}];")
        for child in node.children:
            lines.append(f"  {ident} -> {add(child)};")
        return ident

    for root in roots:
        add(root)
    lines.append("}")
    return "\n".join(lines) + "\n"


def tree_json(roots: Sequence[TreeNode]) -> list[dict[str, Any]]:
    return [r.to_json() for r in roots]


def print_trees(plans: Sequence[Plan], fmt: str, problem: str, console: Console | None = None) -> None:
    """Print the trees of PLANS in FMT (one of :data:`TREE_FORMATS`) on stdout."""
    if fmt == "json":
        print(json.dumps([tree_json(p.tree) for p in plans], indent=1))
        return
    for i, p in enumerate(plans):
        name = problem if len(plans) == 1 else f"{problem} plan {i + 1}"
        if fmt == "dot":
            print(tree_dot(p.tree, name), end="")
        else:
            (console or Console()).print(tree_text(p.tree, name))
