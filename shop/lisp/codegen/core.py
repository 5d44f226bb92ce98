"""The generator's state, its dispatch table and the helpers every form family uses.

A form is compiled in one of five contexts: ``val`` (an expression of its
value), ``test`` (a Python boolean), ``eff`` (statements only), ``ret``
(``return`` statements; tuples in the multiple-value twin of a function)
and ``assign`` (statements storing the value in a named target).  Each
family module registers, per context, a function for each IR node class
(:func:`rule`); a class without one falls back to another context.

Statements are emitted into the Python function being built (:class:`PyFn`)
before the expression that uses them.  :meth:`Gen.value` gives the
:class:`Result` of a form: the statements that must run first plus one
expression.  Whether a form needs the arguments before it held in
temporaries (to keep left-to-right evaluation) is whether its Result carries
statements.
"""

from __future__ import annotations

import ast
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from .. import ir
from ..builtins import BUILTINS
from ..errors import Where
from ..values import Cons, LispArray
from .pyast import (
    HERE,
    Location,
    assign,
    call,
    if_,
    is_int_literal,
    is_simple,
    is_stable,
    item,
    located,
    name,
    num,
    store,
    test_is_not,
    tuple_,
)

__all__ = ["Names", "Result", "PyFn", "Gen", "rule", "Handler", "Pos"]

Pos = tuple[Where, Any] | None
Handler = Callable[..., Any]
H = TypeVar("H", bound=Handler)

CONTEXTS = ("val", "test", "eff", "ret", "assign")
RULES: dict[str, dict[type, Handler]] = {c: {} for c in CONTEXTS}


def rule(context: str, *classes: type) -> Callable[[H], H]:
    """Register the decorated function as how CLASSES compile in CONTEXT."""

    def register(fn: H) -> H:
        for cls in classes:
            RULES[context][cls] = fn
        return fn

    return register


class Names:
    """Program-wide tables: symbols to indices, constants, Python names to Lisp names."""

    def __init__(self) -> None:
        self.symbols: dict[str, int] = {}
        self.constants: list[Any] = []
        self.mutable: list[int] = []  # constants each run copies (literal lists and vectors)
        self.const_ids: dict[tuple[type, Any], int] = {}
        self.described: dict[str, str] = {}  # Python name -> what it is in Lisp (for messages)
        self.counter = itertools.count(1)
        self.keep_trees = False  # keep each chunk's ast tree (for reading and tests; it costs memory and time)

    def index(self, name: str) -> int:
        i = self.symbols.get(name)
        if i is None:
            i = self.symbols[name] = len(self.symbols) + 1
        return i

    def function(self, name: str) -> str:
        i = self.index(name)
        self.described[f"f{i}"] = f"function {name}"
        self.described[f"m{i}"] = f"function {name}"
        return f"f{i}"

    def global_var(self, name: str) -> str:
        i = self.index(name)
        self.described[f"g{i}"] = f"variable {name}"
        return f"g{i}"

    def builtin(self, name: str, kind: str) -> str:
        """The namespace name of a builtin: kind b (callable), w (raw with runtime), x (all values)."""
        return f"{kind}{self.index(name)}"

    def constant(self, value: Any) -> str:
        t = type(value)
        mutable = t is Cons or t is LispArray
        if isinstance(value, float):
            key: tuple[type, Any] = (t, value.hex())  # 0.0 and -0.0 are different constants
        else:
            key = (t, id(value) if mutable or not _hashable(value) else value)
        i = None if mutable else self.const_ids.get(key)
        if i is None:
            i = len(self.constants)
            self.constants.append(value)
            if mutable:
                self.mutable.append(i)
            elif _hashable(value):
                self.const_ids[key] = i
        return f"k{i}"

    def fresh(self, prefix: str) -> str:
        return f"{prefix}{next(self.counter)}"


def _hashable(x: Any) -> bool:
    try:
        hash(x)
    except TypeError:
        return False
    return True


@dataclass
class Result:
    """A form compiled for its value: the statements that must run first, then one expression."""

    stmts: list[ast.stmt]
    expr: ast.expr


_NO_STATEMENTS: list[ast.stmt] = []  # shared, never appended to


class PyFn:
    """The body of one Python function being generated: a stack of open statement lists."""

    def __init__(self, gen: Gen, mv: bool = False, fninfo: ir.FnInfo | None = None) -> None:
        self.gen = gen
        self.body: list[ast.stmt] = []
        self.block = self.body  # where emitted statements go
        self._open: list[tuple[list[ast.stmt], bool]] = []
        self.globals: set[str] = set()
        self.mv = mv
        self.pos: Pos = None
        self.fninfo = fninfo

    def emit(self, stmt: ast.stmt) -> None:
        self.block.append(self.gen.locate(stmt, self.pos))

    def push(self, block: list[ast.stmt], required: bool = True) -> None:
        """Emit into BLOCK (the body of a statement) until :meth:`pop`."""
        self._open.append((self.block, required))
        self.block = block

    def pop(self) -> None:
        block = self.block
        self.block, required = self._open.pop()
        if required and not block:
            block.append(self.gen.locate(ast.Pass(), self.pos))

    def into(self, block: list[ast.stmt], required: bool = True) -> _Into:
        return _Into(self, block, required)

    def capture(self, build: Callable[[], ast.expr]) -> Result:
        """What BUILD emits, kept apart, and the expression it returns."""
        stmts: list[ast.stmt] = []
        self.push(stmts, required=False)
        try:
            e = build()
        finally:
            self.pop()
        return Result(stmts, e)

    def tmp(self) -> str:
        return self.gen.names.fresh("t")

    def tick(self) -> None:
        """Count a step of the run's fuel (function entries)."""
        self.globals.add("_s")
        self.emit(ast.AugAssign(target=store("_s"), op=ast.Sub(), value=num(1)))
        self.emit(if_(located(ast.Compare, left=name("_s"), ops=[ast.Lt()], comparators=[num(0)]),
                      [self.gen.locate(ast.Expr(value=call("_tick")), self.pos)]))

    def loop_counter(self) -> str:
        """A local step counter for a loop (cheaper than the global one); emitted before it."""
        c = self.tmp()
        self.emit(assign(c, name("_CHK")))
        return c

    def loop_tick(self, counter: str) -> None:
        self.emit(ast.AugAssign(target=store(counter), op=ast.Sub(), value=num(1)))
        self.emit(if_(located(ast.Compare, left=name(counter), ops=[ast.Lt()], comparators=[num(0)]),
                      [self.gen.locate(assign(counter, call("_tickn")), self.pos)]))


class _Into:
    def __init__(self, f: PyFn, block: list[ast.stmt], required: bool) -> None:
        self.f, self.block, self.required = f, block, required

    def __enter__(self) -> None:
        self.f.push(self.block, self.required)

    def __exit__(self, *exc: object) -> None:
        self.f.pop()


class Gen:
    """Generates one chunk: dispatches each node to its family's rule for the context."""

    def __init__(self, names: Names, chunk_name: str, root: ir.Node | None = None) -> None:
        from .loops import array_variables  # the loop family knows which arrays stay in locals

        self.names = names
        self.chunk_name = chunk_name
        self.module: list[ast.stmt] = []  # module-level statements (defs)
        self.builtins_used: set[str] = set()
        self.functions: dict[str, str] = {}
        self.where: dict[int, Pos] = {}  # line number -> the Lisp form it came from
        self._lines: dict[int, Location] = {}  # id of a form's position -> its line's location
        self.array_vars = array_variables(root) if root is not None else set()
        self.rows: dict[tuple[ir.Var, ir.Var], str] = {}  # (matrix, row index) -> the row held in a local
        self.exit_flag: str | None = None  # set when the loop being compiled must flag a normal exit

    def line_of(self, pos: Pos) -> Location:
        """The line standing for the form at POS (one line per form, remembered for error messages)."""
        loc = self._lines.get(id(pos))
        if loc is None:
            n = len(self.where) + 1
            self.where[n] = pos
            loc = self._lines[id(pos)] = Location(lineno=n, col_offset=0, end_lineno=n, end_col_offset=0)
        return loc

    def locate(self, stmt: ast.stmt | ast.excepthandler, pos: Pos) -> Any:
        """Put STMT on the line of the form at POS (a run-time error in it names that form)."""
        loc = self.line_of(pos)
        stmt.lineno = stmt.end_lineno = loc["lineno"]
        stmt.col_offset = stmt.end_col_offset = 0
        return stmt

    def enter(self, f: PyFn, node: ir.Node) -> tuple[Pos, Location]:
        """Make NODE's position the current one while it is compiled; return what to restore."""
        saved = f.pos, HERE.loc
        pos = node.pos
        if pos is not None and pos is not f.pos:  # (the current line is always that of f.pos)
            f.pos = pos
            HERE.loc = self.line_of(pos)
        return saved

    @staticmethod
    def leave(f: PyFn, saved: tuple[Pos, Location]) -> None:
        f.pos, HERE.loc = saved

    # -- dispatch -------------------------------------------------------------------------------
    def val(self, node: ir.Node, f: PyFn) -> ast.expr:
        saved = self.enter(f, node)
        try:
            handler = _VAL.get(type(node))
            if handler is not None:
                return handler(self, node, f)  # type: ignore[no-any-return]
            t = f.tmp()
            self.assign(node, f, t)
            return name(t)
        finally:
            self.leave(f, saved)

    def value(self, node: ir.Node, f: PyFn) -> Result:
        """NODE's :class:`Result`: its statements kept apart from the current block."""
        block = f.block
        mark = len(block)
        e = self.val(node, f)
        if len(block) == mark:
            return Result(_NO_STATEMENTS, e)
        stmts = block[mark:]
        del block[mark:]
        return Result(stmts, e)

    def assign(self, node: ir.Node, f: PyFn, target: str) -> None:
        saved = self.enter(f, node)
        try:
            handler = _ASSIGN.get(type(node))
            if handler is not None:
                handler(self, node, f, target)
                return
            e = self.val(node, f)
            if not (isinstance(e, ast.Name) and e.id == target):
                f.emit(assign(target, e))
        finally:
            self.leave(f, saved)

    def eff(self, node: ir.Node, f: PyFn) -> None:
        saved = self.enter(f, node)
        try:
            cls = type(node)
            handler = _EFF.get(cls)
            if handler is not None:
                handler(self, node, f)
            elif cls in _ASSIGN and cls not in _VAL:
                self.assign(node, f, "_")
            else:
                e = self.val(node, f)
                if not is_simple(e):
                    f.emit(ast.Expr(value=e))
        finally:
            self.leave(f, saved)

    def ret(self, node: ir.Node, f: PyFn) -> None:
        saved = self.enter(f, node)
        try:
            handler = _RET.get(type(node))
            if handler is not None:
                handler(self, node, f)
            else:
                f.emit(ast.Return(value=self.mvval(node, f) if f.mv else self.val(node, f)))
        finally:
            self.leave(f, saved)

    def test(self, node: ir.Node, f: PyFn) -> ast.expr:
        saved = self.enter(f, node)
        try:
            handler = _TEST.get(type(node))
            if handler is not None:
                return handler(self, node, f)  # type: ignore[no-any-return]
            return test_is_not(self.named(self.val(node, f), f), name("NIL"))
        finally:
            self.leave(f, saved)

    def mvval(self, node: ir.Node, f: PyFn) -> ast.expr:
        """All the values of NODE, as a Python tuple expression."""
        if isinstance(node, ir.Values):
            return tuple_(self.args(node.args, f))
        if isinstance(node, ir.Call):
            if node.builtin and BUILTINS[node.name].mv is not None:
                args = self.args(node.args, f)
                return call(self.builtin_ref(node.name, "x"), *args)
            if not node.builtin:
                args = self.args(node.args, f)
                self.names.function(node.name)
                return call(f"m{self.names.index(node.name)}", *args)
        if isinstance(node, ir.Progn) and node.body:
            for x in node.body[:-1]:
                self.eff(x, f)
            return self.mvval(node.body[-1], f)
        if isinstance(node, ir.If):
            t = f.tmp()
            branch = if_(self.test(node.test, f))
            f.emit(branch)
            with f.into(branch.body):
                f.emit(assign(t, self.mvval(node.then, f)))
            with f.into(branch.orelse):
                f.emit(assign(t, self.mvval(node.else_, f)))
            return name(t)
        return tuple_([self.val(node, f)])

    # -- helpers --------------------------------------------------------------------------------
    def args(self, nodes: list[ir.Node], f: PyFn) -> list[ast.expr]:
        """Argument expressions, evaluated left to right even when some need statements."""
        out: list[ast.expr] = []
        for node in nodes:
            r = self.value(node, f)
            if r.stmts:
                for j, prev in enumerate(out):
                    if not is_stable(prev):
                        t = f.tmp()
                        f.emit(assign(t, prev))
                        out[j] = name(t)
                f.block.extend(r.stmts)
            out.append(r.expr)
        return out

    def named(self, e: ast.expr, f: PyFn) -> ast.expr:
        """E, or a temporary holding it when it is a number literal (Python rejects ``3 is x``)."""
        if not is_int_literal(e):
            return e
        t = f.tmp()
        f.emit(assign(t, e))
        return name(t)

    def stable(self, e: ast.expr, f: PyFn) -> ast.expr:
        """E as a name that may be read twice (a temporary if need be)."""
        if is_simple(e):
            return e
        t = f.tmp()
        f.emit(assign(t, e))
        return name(t)

    def const(self, value: Any) -> ast.expr:
        t = type(value)
        if t is int:
            return num(value)
        if t is tuple and value == ():
            return name("NIL")
        if t is str and value == "T":
            return name("T")
        return name(self.names.constant(value))

    def builtin_ref(self, lisp_name: str, kind: str) -> str:
        self.builtins_used.add(lisp_name)
        return self.names.builtin(lisp_name, kind)

    def var_ref(self, var: ir.Var) -> ast.expr:
        return item(name(var.py), num(0)) if var.boxed else name(var.py)

    def var_target(self, var: ir.Var) -> ast.expr:
        return item(name(var.py), num(0), ast.Store()) if var.boxed else store(var.py)

    def set_var(self, var: ir.Var, e: ast.expr, f: PyFn) -> None:
        f.emit(assign(self.var_target(var), e))

    def bind_var(self, var: ir.Var, e: ast.expr, f: PyFn) -> None:
        f.emit(assign(var.py, located(ast.List, elts=[e], ctx=ast.Load()) if var.boxed else e))
        self.shadow(var, f)

    def set_global(self, lisp_name: str, e: ast.expr, f: PyFn) -> None:
        g = self.names.global_var(lisp_name)
        f.globals.add(g)
        f.emit(assign(g, e))

    def shadow(self, var: ir.Var, f: PyFn) -> None:
        """Keep the storage and shape of an array variable that is never assigned in locals."""
        if var in self.array_vars:
            v = var.py
            f.emit(assign(tuple_([store(v + "a"), store(v + "b")], ast.Store()), call("_ashape", name(v))))

    def row_of(self, node: ir.Call, matrix: ir.Var) -> str | None:
        """The local holding the row NODE indexes, when the enclosing loop hoisted it."""
        row = node.args[1]
        return self.rows.get((matrix, row.var)) if isinstance(row, ir.Ref) else None

    def shadowed(self, node: ir.Node, f: PyFn) -> ir.Var | None:
        """The array variable NODE reads, when its storage is in this function's locals."""
        if isinstance(node, ir.Ref) and node.var in self.array_vars and node.var.fn is f.fninfo:
            return node.var
        return None


_VAL = RULES["val"]
_TEST = RULES["test"]
_EFF = RULES["eff"]
_RET = RULES["ret"]
_ASSIGN = RULES["assign"]

