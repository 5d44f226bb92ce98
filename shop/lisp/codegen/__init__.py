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
import dis
import io
from dataclasses import dataclass, field
from typing import Any

from .. import ir
from ..errors import Where
from . import binding, blocks, calls, control, data, loops  # noqa: F401 - each registers its rules
from .core import Gen, Names, PyFn
from .functions import function_def
from .pyast import HERE

__all__ = ["Chunk", "Names", "generate_toplevel", "generate_expression"]


@dataclass
class Chunk:
    """One compiled unit: its code, entry name, the tree it came from and its line-to-form map."""

    code: Any
    entry: str
    lines: dict[int, tuple[Where, Any] | None] = field(default_factory=dict)
    builtins: set[str] = field(default_factory=set)
    functions: dict[str, str] = field(default_factory=dict)  # Python def name -> Lisp description
    tree: ast.Module | None = None  # kept only when the program's Names ask for it (keep_trees)

    @property
    def source(self) -> str:
        """What runs, for reading: the tree as Python text when it was kept, else the code disassembled."""
        if self.tree is not None:
            return ast.unparse(self.tree)
        out = io.StringIO()
        dis.dis(self.code, file=out, depth=None)
        return out.getvalue()


def _chunk(gen: Gen, entry: str, body: PyFn, filename: str) -> Chunk:
    args = ast.arguments(posonlyargs=[], args=[], vararg=None, kwonlyargs=[], kw_defaults=[], kwarg=None,
                         defaults=[])
    module = ast.Module(body=[*gen.module, function_def(gen, entry, args, body)], type_ignores=[])
    code = compile(module, filename, "exec")
    return Chunk(code, entry, gen.where, gen.builtins_used, gen.functions, module if gen.names.keep_trees else None)


def generate_toplevel(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk running one top-level form (its entry takes no argument).

    TOP is the analyzer's function for code outside every lambda.
    """
    gen = Gen(names, names.fresh("chunk"), node)
    f = PyFn(gen, fninfo=top)
    saved = HERE.loc
    try:
        HERE.loc = gen.line_of(None)
        gen.ret(node, f)
        entry = names.fresh("E")
        return _chunk(gen, entry, f, f"<lisp:{entry}>")
    finally:
        HERE.loc = saved


def generate_expression(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk of a planner form (its entry takes no argument; bindings come from the run)."""
    return generate_toplevel(node, names, top)
