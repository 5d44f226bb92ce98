"""The intermediate form to Python ``ast`` nodes, compiled once per program.

Each top-level form (and each planner form) becomes a small Python module:
a function per Lisp function, a factory per closure, and an entry function.
The module is a tree of :mod:`ast` nodes built here and handed to
``compile``; no text is parsed.  Its names are only those this package
makes up (``v12``, ``f3``, ``k7``...) and the runtime's helper names; no
symbol, string or other text of the Lisp program is ever put into it
(symbols and constants are passed in a table, by reference; integers are
literals), and it runs in a namespace without Python's builtins, so it can
do only what the generator builds.  Loops and function entries count fuel;
every statement has a line of its own that remembers the Lisp form it came
from, so a run-time error can say where it happened.

The rules are split by IR node family (:mod:`.data`, :mod:`.control`,
:mod:`.binding`, :mod:`.calls` with :mod:`.inline`, :mod:`.functions`,
:mod:`.blocks`, :mod:`.loops`), each registering its functions in the
dispatch table of :mod:`.core`.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from typing import Any

from .. import ir
from ..errors import Where
from . import binding, blocks, calls, control, data, loops  # noqa: F401 - each registers its rules
from .core import Gen, Names, PyFn
from .functions import function_def

__all__ = ["Chunk", "Names", "generate_toplevel", "generate_expression"]


@dataclass
class Chunk:
    """One compiled unit: its code, entry name, the tree it came from and its line-to-form map."""

    code: Any
    entry: str
    tree: ast.Module
    lines: dict[int, tuple[Where, Any] | None] = field(default_factory=dict)
    builtins: set[str] = field(default_factory=set)
    functions: dict[str, str] = field(default_factory=dict)  # Python def name -> Lisp description

    @property
    def source(self) -> str:
        """The tree as Python text, for reading (it is never what runs)."""
        return ast.unparse(self.tree)


def _locate_expressions(module: ast.Module) -> None:
    """Give every node without a line the line of the statement holding it.

    (What :func:`ast.fix_missing_locations` does, in one pass over the
    nodes' dictionaries: its generic walk costs more than the compiling.)
    """
    node_type = ast.AST
    nodes: list[ast.AST] = [module]
    lines = [1]
    pop, push, pop_line, push_line = nodes.pop, nodes.append, lines.pop, lines.append
    while nodes:
        node = pop()
        line = pop_line()
        fields = node.__dict__
        held = fields.get("lineno")
        if held is not None:
            line = held
        elif "lineno" in node._attributes:
            fields["lineno"] = fields["end_lineno"] = line
            fields["col_offset"] = fields["end_col_offset"] = 0
        for value in fields.values():
            if type(value) is list:
                for x in value:
                    if isinstance(x, node_type):
                        push(x)
                        push_line(line)
            elif isinstance(value, node_type):
                push(value)
                push_line(line)


def _chunk(gen: Gen, entry: str, body: PyFn, filename: str) -> Chunk:
    args = ast.arguments(posonlyargs=[], args=[], vararg=None, kwonlyargs=[], kw_defaults=[], kwarg=None,
                         defaults=[])
    module = ast.Module(body=[*gen.module, function_def(gen, entry, args, body)], type_ignores=[])
    _locate_expressions(module)
    code = compile(module, filename, "exec")
    return Chunk(code, entry, module, gen.where, gen.builtins_used, gen.functions)


def generate_toplevel(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk running one top-level form (its entry takes no argument).

    TOP is the analyzer's function for code outside every lambda.
    """
    gen = Gen(names, names.fresh("chunk"), node)
    f = PyFn(gen, fninfo=top)
    f.pos = node.pos
    gen.ret(node, f)
    entry = names.fresh("E")
    return _chunk(gen, entry, f, f"<lisp:{entry}>")


def generate_expression(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk of a planner form (its entry takes no argument; bindings come from the run)."""
    return generate_toplevel(node, names, top)
