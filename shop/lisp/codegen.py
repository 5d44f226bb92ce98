"""The intermediate form to Python source, compiled once per program.

Each top-level form (and each planner form) becomes a small Python module:
a function per Lisp function, a factory per closure, and an entry function.
The generated text holds only names this module makes up (``v12``,
``f3``, ``k7``...), integer literals and the runtime's helper names: no
symbol, string or other text of the Lisp program is ever written into it
(symbols and constants are passed in a table, by reference), and it runs in
a namespace without Python's builtins, so it can do only what the
generator writes.  Loops and function entries count fuel; every emitted
line remembers the Lisp form it came from, so a run-time error can say
where it happened.

Values are produced in one of five contexts: a value (an expression), a
test (a Python boolean), an effect (no value), a return (``return``
statements, tuples in the multiple-value twin of a function), and an
assignment to a named target.  Forms that need statements (loops, blocks,
``unwind-protect``) emit them before the expression that uses their value;
the arguments of a call are then held in temporaries so that they are
still evaluated left to right.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from . import ir
from .builtins import BUILTINS
from .errors import LispProgramError, Where
from .values import NIL, Cons, LispArray

__all__ = ["Chunk", "Names", "generate_toplevel", "generate_expression"]


class Names:
    """Program-wide tables: symbols to indices, constants, Python names to Lisp names."""

    def __init__(self) -> None:
        self.symbols: dict[str, int] = {}
        self.constants: list[Any] = []
        self.mutable: list[int] = []  # constants each run copies (literal lists and vectors)
        self.const_ids: dict[tuple[type, Any], int] = {}
        self.described: dict[str, str] = {}  # Python name -> what it is in Lisp (for messages)
        self.counter = itertools.count(1)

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
class Chunk:
    """One compiled unit: its Python code, entry name and line-to-form map."""

    code: Any
    entry: str
    source: str
    lines: dict[int, tuple[Where, Any] | None] = field(default_factory=dict)
    builtins: set[str] = field(default_factory=set)
    functions: dict[str, str] = field(default_factory=dict)  # Python def name -> Lisp description


class PyFn:
    """The body of one Python function being generated."""

    def __init__(self, gen: Gen, mv: bool = False, fninfo: ir.FnInfo | None = None) -> None:
        self.gen = gen
        self.lines: list[tuple[int, str, Any]] = []
        self.indent = 0
        self.globals: set[str] = set()
        self.mv = mv
        self.pos: tuple[Where, Any] | None = None
        self.fninfo = fninfo

    def emit(self, text: str) -> None:
        self.lines.append((self.indent, text, self.pos))

    def tmp(self) -> str:
        return self.gen.names.fresh("t")

    def tick(self) -> None:
        """Count a step of the run's fuel (function entries)."""
        self.globals.add("_s")
        self.emit("_s -= 1")
        self.emit("if _s < 0: _tick()")

    def loop_counter(self) -> str:
        """A local step counter for a loop (cheaper than the global one); emitted before it."""
        c = self.tmp()
        self.emit(f"{c} = _CHK")
        return c

    def loop_tick(self, counter: str) -> None:
        self.emit(f"{counter} -= 1")
        self.emit(f"if {counter} < 0: {counter} = _tickn()")


_STABLE = re.compile(r"(?:k\d+|-?\d+|\(-\d+\)|NIL|T|None)\Z")
_SIMPLE = re.compile(r"(?:[a-z]\d+|k\d+|-?\d+|\(-\d+\)|NIL|T|None)\Z")


def _stable(e: str) -> bool:
    return bool(_STABLE.match(e))


def _simple(e: str) -> bool:
    return bool(_SIMPLE.match(e))


_COMPARE = {"<": ("<", "lt2"), ">": (">", "gt2"), "<=": ("<=", "le2"), ">=": (">=", "ge2"), "=": ("==", "num_eq2")}
_ARITH = {"+": ("+", "add2"), "-": ("-", "sub2")}
_TYPE_TESTS = {
    "CONSP": "_type({0}) is Cons",
    "ATOM": "_type({0}) is not Cons",
    "LISTP": "(_type({0}) is Cons or {0} is NIL)",
    "NULL": "{0} is NIL",
    "NOT": "{0} is NIL",
    "INTEGERP": "_type({0}) is _int",
    "STRINGP": "_type({0}) is _LS",
    "HASH-TABLE-P": "_type({0}) is _HT",
}


class Gen:
    """Generates one chunk."""

    def __init__(self, names: Names, chunk_name: str, root: ir.Node | None = None) -> None:
        self.names = names
        self.chunk_name = chunk_name
        self.module: list[tuple[int, str, Any]] = []  # module-level lines (defs)
        self.builtins_used: set[str] = set()
        self.functions: dict[str, str] = {}
        self.array_vars = _array_variables(root) if root is not None else set()
        self.rows: dict[tuple[ir.Var, ir.Var], str] = {}  # (matrix, row index) -> the row held in a local

    # -- dispatch ---------------------------------------------------------------------------
    # Each context dispatches on the node's class (``val_If``, ``assign_Loop``...), with the
    # node's position current while its lines are emitted.

    def val(self, node: ir.Node, f: PyFn) -> str:
        with _at(node, f):
            handler = getattr(self, "val_" + type(node).__name__, None)
            if handler is not None:
                return handler(node, f)  # type: ignore[no-any-return]
            t = f.tmp()
            self.assign(node, f, t)
            return t

    def assign(self, node: ir.Node, f: PyFn, target: str) -> None:
        with _at(node, f):
            handler = getattr(self, "assign_" + type(node).__name__, None)
            if handler is not None:
                handler(node, f, target)
                return
            e = self.val(node, f)
            if e != target:
                f.emit(f"{target} = {e}")

    def eff(self, node: ir.Node, f: PyFn) -> None:
        with _at(node, f):
            name = type(node).__name__
            handler = getattr(self, "eff_" + name, None)
            if handler is not None:
                handler(node, f)
            elif hasattr(self, "assign_" + name) and not hasattr(self, "val_" + name):
                self.assign(node, f, "_")
            else:
                e = self.val(node, f)
                if not _simple(e):
                    f.emit(e)

    def ret(self, node: ir.Node, f: PyFn) -> None:
        with _at(node, f):
            handler = getattr(self, "ret_" + type(node).__name__, None)
            if handler is not None:
                handler(node, f)
            else:
                f.emit(f"return {self.mvval(node, f) if f.mv else self.val(node, f)}")

    def test(self, node: ir.Node, f: PyFn) -> str:
        with _at(node, f):
            handler = getattr(self, "test_" + type(node).__name__, None)
            if handler is not None:
                return handler(node, f)  # type: ignore[no-any-return]
            return f"{self.named(self.val(node, f), f)} is not NIL"

    def mvval(self, node: ir.Node, f: PyFn) -> str:
        """All the values of NODE, as a Python tuple expression."""
        if isinstance(node, ir.Values):
            args = self.args(node.args, f)
            return "(" + "".join(a + ", " for a in args) + ")"
        if isinstance(node, ir.Call):
            if node.builtin and BUILTINS[node.name].mv is not None:
                args = self.args(node.args, f)
                return f"{self.builtin_ref(node.name, 'x')}({', '.join(args)})"
            if not node.builtin:
                args = self.args(node.args, f)
                self.names.function(node.name)
                return f"m{self.names.index(node.name)}({', '.join(args)})"
        if isinstance(node, ir.Progn) and node.body:
            for x in node.body[:-1]:
                self.eff(x, f)
            return self.mvval(node.body[-1], f)
        if isinstance(node, ir.If):
            t = f.tmp()
            cond = self.test(node.test, f)
            f.emit(f"if {cond}:")
            f.indent += 1
            f.emit(f"{t} = {self.mvval(node.then, f)}")
            f.indent -= 1
            f.emit("else:")
            f.indent += 1
            f.emit(f"{t} = {self.mvval(node.else_, f)}")
            f.indent -= 1
            return t
        return f"({self.val(node, f)},)"

    # -- helpers -------------------------------------------------------------------------------
    def args(self, nodes: list[ir.Node], f: PyFn) -> list[str]:
        """Argument expressions, evaluated left to right even when some need statements."""
        out: list[str] = []
        for node in nodes:
            mark = len(f.lines)
            e = self.val(node, f)
            if len(f.lines) > mark:
                inserts = []
                for j, prev in enumerate(out):
                    if not _stable(prev):
                        t = f.tmp()
                        inserts.append((f.indent, f"{t} = {prev}", f.pos))
                        out[j] = t
                f.lines[mark:mark] = inserts
            out.append(e)
        return out

    def named(self, e: str, f: PyFn) -> str:
        """E, or a temporary holding it when it is a number literal (Python rejects ``3 is x``)."""
        if not re.match(r"\(?-?\d", e):
            return e
        t = f.tmp()
        f.emit(f"{t} = {e}")
        return t

    def stable(self, e: str, f: PyFn) -> str:
        """E as a name that may be read twice (a temporary if need be)."""
        if _simple(e):
            return e
        t = f.tmp()
        f.emit(f"{t} = {e}")
        return t

    def const(self, value: Any) -> str:
        t = type(value)
        if t is int:
            return str(value) if value >= 0 else f"({value})"
        if t is tuple and value == ():
            return "NIL"
        if t is str and value == "T":
            return "T"
        return self.names.constant(value)

    def builtin_ref(self, name: str, kind: str) -> str:
        self.builtins_used.add(name)
        return self.names.builtin(name, kind)

    def var_ref(self, var: ir.Var) -> str:
        return f"{var.py}[0]" if var.boxed else var.py

    def set_var(self, var: ir.Var, e: str, f: PyFn) -> None:
        f.emit(f"{var.py}[0] = {e}" if var.boxed else f"{var.py} = {e}")

    def bind_var(self, var: ir.Var, e: str, f: PyFn) -> None:
        f.emit(f"{var.py} = [{e}]" if var.boxed else f"{var.py} = {e}")
        self.shadow(var, f)

    def shadow(self, var: ir.Var, f: PyFn) -> None:
        """Keep the storage and shape of an array variable that is never assigned in locals."""
        if var in self.array_vars:
            v = var.py
            f.emit(f"{v}a, {v}b = _ashape({v})")

    def row_of(self, call: ir.Call, matrix: ir.Var) -> str | None:
        """The local holding the row CALL indexes, when the enclosing loop hoisted it."""
        row = call.args[1]
        return self.rows.get((matrix, row.var)) if isinstance(row, ir.Ref) else None

    def shadowed(self, node: ir.Node, f: PyFn) -> ir.Var | None:
        """The array variable NODE reads, when its storage is in this function's locals."""
        if isinstance(node, ir.Ref) and node.var in self.array_vars and node.var.fn is f.fninfo:
            return node.var
        return None

    def sub(self, f: PyFn) -> _Indent:
        return _Indent(f)

    # -- constants and variables --------------------------------------------------------------
    def val_Const(self, node: ir.Const, f: PyFn) -> str:
        return self.const(node.value)

    def test_Const(self, node: ir.Const, f: PyFn) -> str:
        return "False" if node.value == () and type(node.value) is tuple else "True"

    def val_Ref(self, node: ir.Ref, f: PyFn) -> str:
        return self.var_ref(node.var)

    def val_GRef(self, node: ir.GRef, f: PyFn) -> str:
        return self.names.global_var(node.name)

    def val_Splice(self, node: ir.Splice, f: PyFn) -> str:
        return f"_spl({self.names.constant(node.name)})"

    def val_SpliceData(self, node: ir.SpliceData, f: PyFn) -> str:
        return f"_sd({self.names.constant(node.template)})"

    def val_Setq(self, node: ir.Setq, f: PyFn) -> str:
        e = self.val(node.value, f)
        if node.var.boxed:
            f.emit(f"{node.var.py}[0] = {e}")
            return f"{node.var.py}[0]"
        return f"({node.var.py} := {e})"

    def eff_Setq(self, node: ir.Setq, f: PyFn) -> None:
        self.set_var(node.var, self.val(node.value, f), f)

    def val_GSetq(self, node: ir.GSetq, f: PyFn) -> str:
        g = self.names.global_var(node.name)
        f.globals.add(g)
        return f"({g} := {self.val(node.value, f)})"

    def eff_GSetq(self, node: ir.GSetq, f: PyFn) -> None:
        g = self.names.global_var(node.name)
        f.globals.add(g)
        f.emit(f"{g} = {self.val(node.value, f)}")

    # -- if, progn, and, or ----------------------------------------------------------------------
    def capture(self, f: PyFn, build: Callable[[], str]) -> tuple[str, list[tuple[int, str, Any]]]:
        """Generate with BUILD into a separate list of lines (at the current indent)."""
        mark = len(f.lines)
        e = build()
        lines = f.lines[mark:]
        del f.lines[mark:]
        return e, lines

    def splice(self, f: PyFn, lines: list[tuple[int, str, Any]], shift: int) -> None:
        f.lines.extend((i + shift, t, p) for i, t, p in lines)

    def emit_at(self, f: PyFn, shift: int, text: str) -> None:
        f.lines.append((f.indent + shift, text, f.pos))

    def val_If(self, node: ir.If, f: PyFn) -> str:
        return self._if_value(node, f, self.val)

    def test_If(self, node: ir.If, f: PyFn) -> str:
        return self._if_value(node, f, self.test)

    def _if_value(self, node: ir.If, f: PyFn, kind: Callable[[ir.Node, PyFn], str]) -> str:
        cond = self.test(node.test, f)
        a, al = self.capture(f, lambda: kind(node.then, f))
        b, bl = self.capture(f, lambda: kind(node.else_, f))
        if not al and not bl:
            if cond == "True":
                return a
            return f"({a} if {cond} else {b})"
        t = f.tmp()
        f.emit(f"if {cond}:")
        self.splice(f, al, 1)
        self.emit_at(f, 1, f"{t} = {a}")
        f.emit("else:")
        self.splice(f, bl, 1)
        self.emit_at(f, 1, f"{t} = {b}")
        return t

    def _if_statement(self, node: ir.If, f: PyFn, cond: str, branch: Callable[[ir.Node], None]) -> None:
        f.emit(f"if {cond}:")
        with self.sub(f):
            branch(node.then)
        rest = node.else_
        while isinstance(rest, ir.If):
            c, lines = self.capture(f, lambda r=rest: self.test(r.test, f))  # type: ignore[misc]
            if lines:
                break
            f.emit(f"elif {c}:")
            with self.sub(f):
                branch(rest.then)
            rest = rest.else_
        f.emit("else:")
        with self.sub(f):
            branch(rest)

    def assign_If(self, node: ir.If, f: PyFn, target: str) -> None:
        self._if_statement(node, f, self.test(node.test, f), lambda n: self.assign(n, f, target))

    def eff_If(self, node: ir.If, f: PyFn) -> None:
        cond = self.test(node.test, f)
        then_nil = isinstance(node.then, ir.Const)
        else_nil = isinstance(node.else_, ir.Const)
        if then_nil and else_nil:
            if cond not in ("True", "False"):
                f.emit(cond)
            return
        if else_nil:
            f.emit(f"if {cond}:")
            with self.sub(f):
                self.eff(node.then, f)
            return
        if then_nil:
            f.emit(f"if not ({cond}):")
            with self.sub(f):
                self.eff(node.else_, f)
            return
        self._if_statement(node, f, cond, lambda n: self.eff(n, f))

    def ret_If(self, node: ir.If, f: PyFn) -> None:
        self._if_statement(node, f, self.test(node.test, f), lambda n: self.ret(n, f))

    def _last(self, node: ir.Progn, f: PyFn) -> ir.Node:
        """Emit all but the last form of NODE for effect; the last (NIL when empty) gives the value."""
        for x in node.body[:-1]:
            self.eff(x, f)
        return node.body[-1] if node.body else ir.Const(NIL)

    def val_Progn(self, node: ir.Progn, f: PyFn) -> str:
        return self.val(self._last(node, f), f)

    def test_Progn(self, node: ir.Progn, f: PyFn) -> str:
        return self.test(self._last(node, f), f)

    def eff_Progn(self, node: ir.Progn, f: PyFn) -> None:
        for x in node.body:
            self.eff(x, f)

    def ret_Progn(self, node: ir.Progn, f: PyFn) -> None:
        self.ret(self._last(node, f), f)

    def assign_Progn(self, node: ir.Progn, f: PyFn, target: str) -> None:
        self.assign(self._last(node, f), f, target)

    def _parts(self, nodes: list[ir.Node], f: PyFn, last_kind: Callable[[ir.Node, PyFn], str],
               kind: Callable[[ir.Node, PyFn], str]) -> list[tuple[str, list[tuple[int, str, Any]]]]:
        parts = [self.capture(f, lambda n=n: kind(n, f)) for n in nodes[:-1]]  # type: ignore[misc]
        parts.append(self.capture(f, lambda: last_kind(nodes[-1], f)))
        return parts

    def _nested_and(self, f: PyFn, parts: list[tuple[str, list[Any]]], target: str, fail: str) -> None:
        f.emit(f"{target} = {fail}")
        depth = 0
        for e, lines in parts[:-1]:
            self.splice(f, lines, depth)
            self.emit_at(f, depth, f"if {e}:")
            depth += 1
        e, lines = parts[-1]
        self.splice(f, lines, depth)
        self.emit_at(f, depth, f"{target} = {e}")

    def test_And(self, node: ir.And, f: PyFn) -> str:
        parts = self._parts(node.args, f, self.test, self.test)
        if not any(lines for _, lines in parts):
            return "(" + " and ".join(e for e, _ in parts) + ")"
        t = f.tmp()
        self._nested_and(f, parts, t, "False")
        return t

    def val_And(self, node: ir.And, f: PyFn) -> str:
        parts = self._parts(node.args, f, self.val, self.test)
        if not any(lines for _, lines in parts):
            return f"({parts[-1][0]} if {' and '.join(e for e, _ in parts[:-1])} else NIL)"
        t = f.tmp()
        self._nested_and(f, parts, t, "NIL")
        return t

    def _nested_or(self, f: PyFn, parts: list[tuple[str, list[Any]]], target: str, boolean: bool) -> None:
        depth = 0
        for k, (e, lines) in enumerate(parts):
            self.splice(f, lines, depth)
            self.emit_at(f, depth, f"{target} = {e}")
            if k < len(parts) - 1:
                self.emit_at(f, depth, f"if not {target}:" if boolean else f"if {target} is NIL:")
                depth += 1

    def test_Or(self, node: ir.Or, f: PyFn) -> str:
        parts = self._parts(node.args, f, self.test, self.test)
        if not any(lines for _, lines in parts):
            return "(" + " or ".join(e for e, _ in parts) + ")"
        t = f.tmp()
        self._nested_or(f, parts, t, True)
        return t

    def val_Or(self, node: ir.Or, f: PyFn) -> str:
        parts = self._parts(node.args, f, self.val, self.val)
        if not any(lines for _, lines in parts):
            expr = parts[-1][0]
            for e, _ in reversed(parts[:-1]):
                t = f.tmp()
                expr = f"({t} if ({t} := {e}) is not NIL else {expr})"
            return expr
        t = f.tmp()
        self._nested_or(f, parts, t, False)
        return t

    # -- let ------------------------------------------------------------------------------------
    def _let_open(self, node: ir.Let, f: PyFn) -> list[tuple[str, str]]:
        """Bind NODE's variables; return the special variables to restore (global, saved)."""
        specials: list[tuple[str, str]] = []
        pending: list[tuple[str, str]] = []
        for target, init in node.binds:
            e = self.val(init, f)
            if isinstance(target, ir.Var):
                self.bind_var(target, e, f)
            else:
                g = self.names.global_var(target)
                f.globals.add(g)
                if node.sequential:
                    saved = f.tmp()
                    f.emit(f"{saved} = _G.get('{g}', _U)")
                    f.emit(f"{g} = {e}")
                    specials.append((g, saved))
                    f.emit("try:")
                    f.indent += 1
                else:
                    value = self.stable(e, f) if not _stable(e) else e
                    pending.append((g, value))
        for g, value in pending:
            saved = f.tmp()
            f.emit(f"{saved} = _G.get('{g}', _U)")
            f.emit(f"{g} = {value}")
            specials.append((g, saved))
            f.emit("try:")
            f.indent += 1
        return specials

    def _let_close(self, specials: list[tuple[str, str]], f: PyFn) -> None:
        for g, saved in reversed(specials):
            f.indent -= 1
            f.emit("finally:")
            with self.sub(f):
                f.emit(f"if {saved} is _U: _G.pop('{g}', None)")
                f.emit(f"else: {g} = {saved}")

    def _let(self, node: ir.Let, f: PyFn, body: Callable[[ir.Node], Any]) -> Any:
        specials = self._let_open(node, f)
        result = body(node.body)
        self._let_close(specials, f)
        return result

    def _has_specials(self, node: ir.Let) -> bool:
        return any(not isinstance(t, ir.Var) for t, _ in node.binds)

    def val_Let(self, node: ir.Let, f: PyFn) -> str:
        if self._has_specials(node):
            t = f.tmp()
            self.assign_Let(node, f, t)
            return t
        return self._let(node, f, lambda b: self.val(b, f))  # type: ignore[no-any-return]

    def test_Let(self, node: ir.Let, f: PyFn) -> str:
        if self._has_specials(node):
            t = f.tmp()
            self._let(node, f, lambda b: f.emit(f"{t} = {self.test(b, f)}"))
            return t
        return self._let(node, f, lambda b: self.test(b, f))  # type: ignore[no-any-return]

    def assign_Let(self, node: ir.Let, f: PyFn, target: str) -> None:
        self._let(node, f, lambda b: self.assign(b, f, target))

    def eff_Let(self, node: ir.Let, f: PyFn) -> None:
        self._let(node, f, lambda b: self.eff(b, f))

    def ret_Let(self, node: ir.Let, f: PyFn) -> None:
        self._let(node, f, lambda b: self.ret(b, f))

    # -- calls ------------------------------------------------------------------------------------
    def val_Call(self, node: ir.Call, f: PyFn) -> str:
        if node.builtin:
            inline = _INLINE.get(node.name)
            if inline is not None:
                e = inline(self, node, f)
                if e is not None:
                    return e
            args = self.args(node.args, f)
            b = BUILTINS[node.name]
            if b.needs_rt:
                return f"{self.builtin_ref(node.name, 'w')}(_rt{''.join(', ' + a for a in args)})"
            return f"{self.builtin_ref(node.name, 'b')}({', '.join(args)})"
        args = self.args(node.args, f)
        return f"{self.names.function(node.name)}({', '.join(args)})"

    def eff_Call(self, node: ir.Call, f: PyFn) -> None:
        if node.builtin and node.name in ("(SETF AREF)", "(SETF SVREF)") and 3 <= len(node.args) <= 4:
            var = self.shadowed(node.args[0], f)
            if var is not None:
                v = var.py
                idx = [self.stable(e, f) for e in self.args(node.args[1:], f)]
                if len(idx) == 2:
                    i, value = idx
                    f.emit(f"if {i} >= 0: {v}a[{i}] = {value}")
                    f.emit(f"else: _aset1({v}, {i}, {value})")
                else:
                    i, j, value = idx
                    row = self.row_of(node, var)
                    if row is not None:
                        f.emit(f"if {j} >= 0: {row}[{j}] = {value}")
                    else:
                        f.emit(f"if ({i} | {j}) >= 0: {v}b[{i}][{j}] = {value}")
                    f.emit(f"else: _aset2({v}, {i}, {j}, {value})")
                return
        e = self.val_Call(node, f)
        if not _simple(e):
            f.emit(e)

    def test_Call(self, node: ir.Call, f: PyFn) -> str:
        if node.builtin:
            inline = _INLINE_TEST.get(node.name)
            if inline is not None:
                e = inline(self, node, f)
                if e is not None:
                    return e
        return f"{self.named(self.val(node, f), f)} is not NIL"

    def val_LCall(self, node: ir.LCall, f: PyFn) -> str:
        return f"{self.var_ref(node.var)}({', '.join(self.args(node.args, f))})"

    def val_FCall(self, node: ir.FCall, f: PyFn) -> str:
        fn = node.fn
        if isinstance(fn, ir.FRef) and not node.spread:
            return self.val_Call(ir.Call(fn.name, node.args, fn.builtin), f)
        if isinstance(fn, ir.FRef):
            head = self.val_FRef(fn, f)
            args = self.args(node.args, f)
        else:
            exprs = self.args([fn, *node.args], f)
            e = self.stable(exprs[0], f)
            head = f"({e} if _type({e}) is _FT else _fn({e}))"
            args = exprs[1:]
        if node.spread:
            if not args:
                raise LispProgramError("apply: expected a list of arguments")
            return f"{head}({''.join(a + ', ' for a in args[:-1])}*_items({args[-1]}))"
        return f"{head}({', '.join(args)})"

    def val_FRef(self, node: ir.FRef, f: PyFn) -> str:
        if node.builtin:
            return self.builtin_ref(node.name, "b")
        return self.names.function(node.name)

    # -- functions ---------------------------------------------------------------------------------
    def val_Lambda(self, node: ir.Lambda, f: PyFn) -> str:
        return self.closure(node, f, mv=False)

    def closure(self, node: ir.Lambda, f: PyFn, mv: bool, skip: frozenset[ir.Var] = frozenset()) -> str:
        """The expression making NODE's function (its definition is emitted at module level)."""
        name = self.names.fresh("L")
        free = [v for v in node.fn.free if v not in skip]
        body = self.function_body(node, mv)
        self.functions[name] = node.name
        self.names.described[name] = f"function {node.name}"
        label = self.names.constant(node.name)
        params = self.params(node)
        if not free:
            self._module_def(name, params, body)
            self.module.append((0, f"{name}.lisp_name = {label}", None))
            return name
        factory = self.names.fresh("M")
        lines: list[tuple[int, str, Any]] = [(0, f"def {factory}({', '.join(v.py for v in free)}):", None)]
        lines += [(i + 1, t, p) for i, t, p in self._def_lines(name, params, body)]
        lines.append((1, f"{name}.lisp_name = {label}", None))
        lines.append((1, f"return {name}", None))
        self.module.extend(lines)
        return f"{factory}({', '.join(v.py for v in free)})"

    def _module_def(self, name: str, params: str, body: PyFn) -> None:
        self.module.extend(self._def_lines(name, params, body))

    def _def_lines(self, name: str, params: str, body: PyFn) -> list[tuple[int, str, Any]]:
        out: list[tuple[int, str, Any]] = [(0, f"def {name}({params}):", body.lines[0][2] if body.lines else None)]
        if body.globals:
            out.append((1, "global " + ", ".join(sorted(body.globals)), None))
        out += [(i + 1, t, p) for i, t, p in body.lines]
        if not body.lines:
            out.append((1, "return NIL", None))
        return out

    def params(self, node: ir.Lambda) -> str:
        parts = [v.py for v in node.req]
        parts += [f"{v.py}=_U" for v, _, _ in node.opt]
        if node.rest is not None or node.key_rest:
            parts.append("*" + (node.rest.py if node.rest is not None else "_krest"))
        return ", ".join(parts)

    def function_body(self, node: ir.Lambda, mv: bool) -> PyFn:
        f = PyFn(self, mv, node.fn)
        f.pos = node.pos
        f.tick()

        def box(var: ir.Var) -> None:
            if var.boxed:
                f.emit(f"{var.py} = [{var.py}]")
            self.shadow(var, f)

        for var in node.req:
            box(var)
        for var, default, supplied in node.opt:
            if supplied is not None:
                self.bind_var(supplied, f"(T if {var.py} is not _U else NIL)", f)
            f.emit(f"if {var.py} is _U:")
            with self.sub(f):
                f.emit(f"{var.py} = {self.val(default, f) if default is not None else 'NIL'}")
            box(var)
        restname = node.rest.py if node.rest is not None else "_krest"
        if node.keys or node.key_rest:
            names = self.names.constant(tuple(k for k, _, _, _ in node.keys))
            kv = f.tmp()
            f.emit(f"{kv} = _keys({restname}, {names}, {node.allow_other})")
        if node.rest is not None:
            f.emit(f"{node.rest.py} = _tolist({node.rest.py})")
            box(node.rest)
        if node.keys:
            for i, (_, var, default, supplied) in enumerate(node.keys):
                f.emit(f"{var.py} = {kv}[{i}]")
                if supplied is not None:
                    self.bind_var(supplied, f"(T if {var.py} is not _U else NIL)", f)
                f.emit(f"if {var.py} is _U:")
                with self.sub(f):
                    f.emit(f"{var.py} = {self.val(default, f) if default is not None else 'NIL'}")
                box(var)
        for var, init in node.aux:
            self.bind_var(var, self.val(init, f), f)
        if node.specials:
            let = ir.Let([(name, ir.Ref(var)) for var, name in node.specials], node.body, False)
            self.ret(let, f)
        else:
            self.ret(node.body, f)
        return f

    def val_Defun(self, node: ir.Defun, f: PyFn) -> str:
        fname = self.names.function(node.name)
        i = self.names.index(node.name)
        plain = self.closure(node.fn, f, mv=False)
        twin = self.closure(node.fn, f, mv=True)
        f.globals.update((fname, f"m{i}"))
        f.emit(f"{fname} = {plain}")
        f.emit(f"m{i} = {twin}")
        return self.names.constant(node.name)

    def assign_Labels(self, node: ir.Labels, f: PyFn, target: str) -> None:
        self._labels(node, f)
        self.assign(node.body, f, target)

    def ret_Labels(self, node: ir.Labels, f: PyFn) -> None:
        self._labels(node, f)
        self.ret(node.body, f)

    def eff_Labels(self, node: ir.Labels, f: PyFn) -> None:
        self._labels(node, f)
        self.eff(node.body, f)

    def _labels(self, node: ir.Labels, f: PyFn) -> None:
        members = frozenset(v for v, _ in node.fns)
        outer: list[ir.Var] = []
        for _, lam in node.fns:
            for v in lam.fn.free:
                if v not in members and v not in outer:
                    outer.append(v)
        factory = self.names.fresh("G")
        lines: list[tuple[int, str, Any]] = [(0, f"def {factory}({', '.join(v.py for v in outer)}):", None)]
        for var, lam in node.fns:
            body = self.function_body(lam, mv=False)
            name = var.py
            self.functions[name] = lam.name
            self.names.described[name] = f"function {lam.name}"
            lines += [(i + 1, t, p) for i, t, p in self._def_lines(name, self.params(lam), body)]
            lines.append((1, f"{name}.lisp_name = {self.names.constant(lam.name)}", None))
        lines.append((1, "return (" + "".join(v.py + ", " for v, _ in node.fns) + ")", None))
        self.module.extend(lines)
        f.emit(f"({''.join(v.py + ', ' for v, _ in node.fns)}) = {factory}({', '.join(v.py for v in outer)})")

    # -- blocks -------------------------------------------------------------------------------------
    def _catch_exits_open(self, info: ir.BlockInfo | None, f: PyFn) -> None:
        """Open the ``try`` that catches the ``return-from`` forms raised to INFO (if any are)."""
        if info is not None and info.raises:
            assert info.tag is not None
            f.emit(f"{info.tag.py} = _Tag()")
            f.emit("try:")
            f.indent += 1

    def _catch_exits_close(self, info: ir.BlockInfo | None, f: PyFn, result: str) -> None:
        """Close it: a raised exit's value becomes RESULT."""
        if info is not None and info.raises:
            assert info.tag is not None
            f.indent -= 1
            e = f.tmp()
            f.emit(f"except _BX as {e}:")
            with self.sub(f):
                f.emit(f"if {e}.tag is not {info.tag.py}: raise")
                f.emit(f"{result} = {e}.value")

    def _block(self, info: ir.BlockInfo, f: PyFn, body: Callable[[], None], result: str | None) -> None:
        """Run BODY inside the constructs that INFO's exits need (try for raises, a loop for breaks)."""
        self._catch_exits_open(info, f)
        if info.breaks:
            f.emit("while True:")
            f.indent += 1
            body()
            f.emit("break")
            f.indent -= 1
        else:
            body()
        self._catch_exits_close(info, f, info.py)

    def assign_Block(self, node: ir.Block, f: PyFn, target: str) -> None:
        info = node.info
        if not info.breaks and not info.raises:
            self.assign(node.body, f, target)
            return
        self._block(info, f, lambda: self.assign(node.body, f, info.py), info.py)
        f.emit(f"{target} = {info.py}")

    def ret_Block(self, node: ir.Block, f: PyFn) -> None:
        info = node.info
        if not info.breaks and not info.raises:
            self.ret(node.body, f)
            return
        self._block(info, f, lambda: self.assign(node.body, f, info.py), info.py)
        f.emit(f"return {info.py}" if not f.mv else f"return ({info.py},)")

    def val_ReturnFrom(self, node: ir.ReturnFrom, f: PyFn) -> str:
        info = node.info
        if node.mode == "return":
            self.ret(node.value, f)
        elif node.mode == "break":
            self.assign(node.value, f, info.py)
            f.emit("break")
        else:
            assert info.tag is not None
            f.emit(f"raise _BX({info.tag.py}, {self.val(node.value, f)})")
        return "NIL"

    def eff_ReturnFrom(self, node: ir.ReturnFrom, f: PyFn) -> None:
        self.val_ReturnFrom(node, f)

    # -- loops ------------------------------------------------------------------------------------------
    def assign_Loop(self, node: ir.Loop, f: PyFn, target: str) -> None:
        info = node.block
        result = info.py if info is not None else f.tmp()
        self._catch_exits_open(info, f)
        self._loop(node, f, result)
        self._catch_exits_close(info, f, result)
        if target != result:
            f.emit(f"{target} = {result}")

    def _refers(self, nodes: list[Any], var: ir.Var) -> bool:
        stack = list(nodes)
        while stack:
            n = stack.pop()
            if isinstance(n, (ir.Ref, ir.Setq)) and n.var is var:
                return True
            stack.extend(ir.children(n))
        return False

    def _loop(self, node: ir.Loop, f: PyFn, result: str) -> None:
        for var, init in node.inits:
            self.bind_var(var, self.val(init, f), f)
        for x in node.prologue:
            self.eff(x, f)
        returns = node.block is not None and node.block.breaks
        flag = f.tmp() if returns else None  # True when the loop ends normally (not by return)
        if flag is not None:
            f.emit(f"{flag} = False")
        if node.first is not None:
            f.emit(f"{node.first.py} = True")
        counter = f.loop_counter()
        saved_rows = self.rows
        self.rows = {**saved_rows, **self._hoist_rows(node, f)}
        assign, step = self._header(node, f)
        saved_exit = getattr(self, "_exit_flag", None)
        self._exit_flag = flag
        try:
            with self.sub(f):
                f.loop_tick(counter)
                assign()
                self._later_drivers(node, f)
                for x in node.body:
                    self.eff(x, f)
                if node.first is not None:
                    f.emit(f"{node.first.py} = False")
                if step is not None:
                    step()
        finally:
            self._exit_flag = saved_exit
            self.rows = saved_rows
        if flag is not None:
            f.emit("else:")
            with self.sub(f):
                f.emit(f"{flag} = True")
            f.emit(f"if {flag}:")
            f.indent += 1
        for x in node.epilogue:
            self.eff(x, f)
        self.assign(node.result, f, result)
        if flag is not None:
            f.indent -= 1

    def _hoist_rows(self, node: ir.Loop, f: PyFn) -> dict[tuple[ir.Var, ir.Var], str]:
        """Hold in locals the matrix rows the loop body indexes with a row that the loop never changes.

        ``(aref m i j)`` in a loop over J reads row I of M on every
        iteration; when nothing in the loop binds or assigns I (nor M, which
        is never assigned), the row is looked up once, before the loop.
        """
        changed: set[ir.Var] = set()
        stack: list[Any] = [node]
        while stack:
            n = stack.pop()
            if isinstance(n, ir.Setq):
                changed.add(n.var)
            elif isinstance(n, (ir.Let, ir.Do)):
                changed.update(t for t, *_ in n.binds if isinstance(t, ir.Var))
            elif isinstance(n, ir.Loop):
                changed.update(v for v, _ in n.inits)
                for d, _ in n.drivers:
                    changed.update(getattr(d, k) for k in ("var", "key", "value") if getattr(d, k, None) is not None)
            elif isinstance(n, ir.MVBind):
                changed.update(v for v in n.vars if isinstance(v, ir.Var))
            stack.extend(ir.children(n))
        found: dict[tuple[ir.Var, ir.Var], str] = {}
        for n in self._walk(list(node.body)):
            if not (isinstance(n, ir.Call) and n.builtin and n.name in ("AREF", "(SETF AREF)")
                    and len(n.args) == (3 if n.name == "AREF" else 4)):
                continue
            matrix, row = self.shadowed(n.args[0], f), n.args[1]
            if matrix is None or not isinstance(row, ir.Ref) or row.var in changed or row.var.boxed:
                continue
            key = (matrix, row.var)
            if key not in found and key not in self.rows:
                name = f.tmp()
                f.emit(f"{name} = _arow({matrix.py}, {matrix.py}b, {self.var_ref(row.var)})")
                found[key] = name
        return found

    def _walk(self, nodes: list[Any]) -> Iterator[Any]:
        stack = list(nodes)
        while stack:
            n = stack.pop()
            yield n
            if not isinstance(n, (ir.Loop, ir.Do, ir.Lambda)):
                stack.extend(ir.children(n))

    def _header(self, node: ir.Loop, f: PyFn) -> tuple[Callable[[], None], Callable[[], None] | None]:
        """Open the Python loop of the first driver.

        Returns what assigns the driver's variable at the top of each
        iteration, and what steps it at the end (None when Python's loop steps it).
        """
        if not node.drivers:
            f.emit("while True:")
            return (lambda: None), None
        d, post = node.drivers[0]

        def with_post(assign: Callable[[], None] | None) -> Callable[[], None]:
            def run() -> None:
                if assign is not None:
                    assign()
                for x in post:
                    self.eff(x, f)

            return run

        if isinstance(d, ir.RangeDriver):
            if d.end is not None and not d.var.boxed and not self._refers(node.epilogue + [node.result], d.var) \
                    and not self._assigns_in_body(node, d.var):
                start = self.val(d.start, f)
                end = self.val(d.end, f)
                step = self.val(d.step, f)
                ops = {"<": "0", "<=": "1", ">": "2", ">=": "3"}
                f.emit(f"for {d.var.py} in _range({start}, {end}, {step}, {ops[d.test]}):")
                return with_post(None), None
            # a while loop: the test at the top, the step at the end of the body
            ref = self.var_ref(d.var)
            if d.end is not None:
                end = self.stable(self.val(d.end, f), f)
                f.emit(f"while {self._compare_expr(d.test, ref, end)}:")
            else:
                f.emit("while True:")
            step_expr = self.stable(self.val(d.step, f), f) if d.end is None else self.val(d.step, f)
            return with_post(None), lambda: self.set_var(d.var, f"_add2({ref}, {step_expr})", f)
        if isinstance(d, ir.ListDriver):
            cursor = d.cursor.py
            by = self.stable(self.val(d.by, f), f) if d.by is not None else None
            f.emit(f"{cursor} = {self.val(d.items, f)}")
            f.emit(f"while _type({cursor}) is Cons:")

            def assign() -> None:
                (self.bind_var if d.rebind else self.set_var)(d.var, cursor if d.on else f"{cursor}.car", f)
                f.emit(f"{cursor} = {cursor}.cdr" if by is None else f"{cursor} = _fn({by})({cursor})")

            return with_post(assign), None
        if isinstance(d, ir.VectorDriver):
            item = f.tmp()
            f.emit(f"for {item} in _vitems({self.val(d.vector, f)}):")
            return with_post(lambda: self.set_var(d.var, item, f)), None
        if isinstance(d, ir.HashDriver):
            k, v = f.tmp(), f.tmp()
            f.emit(f"for {k}, {v} in _hitems({self.val(d.table, f)}):")

            def assign_kv() -> None:
                if d.key is not None:
                    self.set_var(d.key, k, f)
                if d.value is not None:
                    self.set_var(d.value, v, f)

            return with_post(assign_kv), None
        if isinstance(d, ir.RepeatDriver):
            f.emit(f"for _ in _repeat({self.val(d.count, f)}):")
            return with_post(None), None
        if isinstance(d, ir.EqualsDriver):
            self.set_var(d.var, self.val(d.init, f), f)
            f.emit("while True:")
            then = d.then if d.then is not None else d.init
            return with_post(None), lambda: self.set_var(d.var, self.val(then, f), f)
        raise LispProgramError(f"unknown loop driver {d!r}")

    def _assigns_in_body(self, node: ir.Loop, var: ir.Var) -> bool:
        for n in self._walk(list(node.body) + [p for _, post in node.drivers for p in post]):
            if isinstance(n, ir.Setq) and n.var is var:
                return True
        return False

    def _exit(self, f: PyFn) -> None:
        """Leave the loop normally (its epilogue runs)."""
        flag = getattr(self, "_exit_flag", None)
        if flag is not None:
            f.emit(f"{flag} = True")
        f.emit("break")

    def _later_drivers(self, node: ir.Loop, f: PyFn) -> None:
        first = node.first.py if node.first is not None else None
        for d, post in node.drivers[1:]:
            assert first is not None
            if isinstance(d, ir.RangeDriver):
                ref = self.var_ref(d.var)
                step = self.val(d.step, f)
                f.emit(f"if not {first}:")
                with self.sub(f):
                    self.set_var(d.var, f"_add2({ref}, {step})", f)
                if d.end is not None:
                    end = self.val(d.end, f)
                    f.emit(f"if not ({self._compare_expr(d.test, ref, end)}):")
                    with self.sub(f):
                        self._exit(f)
            elif isinstance(d, ir.ListDriver):
                cursor = d.cursor.py
                f.emit(f"if {first}:")
                with self.sub(f):
                    f.emit(f"{cursor} = {self.val(d.items, f)}")
                f.emit("else:")
                with self.sub(f):
                    if d.by is None:
                        f.emit(f"{cursor} = {cursor}.cdr")
                    else:
                        f.emit(f"{cursor} = _fn({self.val(d.by, f)})({cursor})")
                f.emit(f"if _type({cursor}) is not Cons:")
                with self.sub(f):
                    self._exit(f)
                self.set_var(d.var, cursor if d.on else f"{cursor}.car", f)
            elif isinstance(d, (ir.VectorDriver, ir.HashDriver, ir.RepeatDriver)):
                cursor = d.cursor.py
                if isinstance(d, ir.VectorDriver):
                    source = f"_vitems({self.val(d.vector, f)})"
                elif isinstance(d, ir.HashDriver):
                    source = f"_hitems({self.val(d.table, f)})"
                else:
                    source = f"_repeat({self.val(d.count, f)})"
                f.emit(f"if {first}: {cursor} = _iter({source})")
                item = f.tmp()
                f.emit(f"{item} = _next({cursor}, _U)")
                f.emit(f"if {item} is _U:")
                with self.sub(f):
                    self._exit(f)
                if isinstance(d, ir.VectorDriver):
                    self.set_var(d.var, item, f)
                elif isinstance(d, ir.HashDriver):
                    if d.key is not None:
                        self.set_var(d.key, f"{item}[0]", f)
                    if d.value is not None:
                        self.set_var(d.value, f"{item}[1]", f)
            elif isinstance(d, ir.EqualsDriver):
                then = d.then if d.then is not None else d.init
                f.emit(f"if {first}:")
                with self.sub(f):
                    self.set_var(d.var, self.val(d.init, f), f)
                f.emit("else:")
                with self.sub(f):
                    self.set_var(d.var, self.val(then, f), f)
            for x in post:
                self.eff(x, f)

    def _compare_expr(self, test: str, a: str, b: str) -> str:
        op, fn = _COMPARE[test]
        return f"({a} {op} {b} if _type({a}) is _int is _type({b}) else _{fn}({a}, {b}))"

    def eff_BreakIf(self, node: ir.BreakIf, f: PyFn) -> None:
        cond = self.test(node.test, f)
        f.emit(f"if not ({cond}):" if node.negate else f"if {cond}:")
        with self.sub(f):
            self._exit(f)

    def eff_Collect(self, node: ir.Collect, f: PyFn) -> None:
        value = self.val(node.value, f)
        head, tail = self.var_ref(node.head), self.var_ref(node.tail)
        if node.kind == "collect":
            cell = f.tmp()
            f.emit(f"{cell} = _kons({value}, NIL)")
            first, last = cell, cell
        else:
            pair = f.tmp()
            f.emit(f"{pair} = _chain({value}, {node.kind == 'append'})")
            f.emit(f"if {pair} is not None:")
            f.indent += 1
            first, last = f"{pair}[0]", f"{pair}[1]"
        f.emit(f"if {tail} is NIL:")
        with self.sub(f):
            self.set_var(node.head, first, f)
        f.emit("else:")
        with self.sub(f):
            f.emit(f"{tail}.cdr = {first}")
        self.set_var(node.tail, last, f)
        if node.kind != "collect":
            f.indent -= 1
        _ = head

    def assign_Do(self, node: ir.Do, f: PyFn, target: str) -> None:
        info = node.block
        result = info.py
        let = ir.Let([(t, init) for t, init, _ in node.binds], ir.Const(NIL), node.sequential)
        specials = self._let_open(let, f)
        self._catch_exits_open(info, f)
        mark = len(f.lines)
        cond = self.test(node.end, f)
        pure = len(f.lines) == mark
        if not pure:
            del f.lines[mark:]
        flag = None
        counter = f.loop_counter()
        if pure:
            f.emit(f"while not ({cond}):")
        else:
            flag = f.tmp()
            f.emit(f"{flag} = False")
            f.emit("while True:")
        with self.sub(f):
            f.loop_tick(counter)
            if not pure:
                cond = self.test(node.end, f)
                f.emit(f"if {cond}:")
                with self.sub(f):
                    f.emit(f"{flag} = True")
                    f.emit("break")
            self.eff(node.body, f)
            steps = [(t, s) for t, _, s in node.binds if s is not None]
            if node.sequential or len(steps) <= 1:
                for t, s in steps:
                    self._set_target(t, self.val(s, f), f)
            else:
                temps = []
                for t, s in steps:
                    tmp = f.tmp()
                    f.emit(f"{tmp} = {self.val(s, f)}")
                    temps.append((t, tmp))
                for t, tmp in temps:
                    self._set_target(t, tmp, f)
        if pure:
            f.emit("else:")
        else:
            f.emit(f"if {flag}:")
        with self.sub(f):
            self.assign(node.result, f, result)
        self._catch_exits_close(info, f, result)
        self._let_close(specials, f)
        if target != result:
            f.emit(f"{target} = {result}")

    def _set_target(self, t: ir.Var | str, e: str, f: PyFn) -> None:
        if isinstance(t, ir.Var):
            self.set_var(t, e, f)
        else:
            g = self.names.global_var(t)
            f.globals.add(g)
            f.emit(f"{g} = {e}")

    # -- non-local control ---------------------------------------------------------------------------------
    def assign_UnwindProtect(self, node: ir.UnwindProtect, f: PyFn, target: str) -> None:
        f.emit("try:")
        with self.sub(f):
            self.assign(node.form, f, target)
        f.emit("finally:")
        with self.sub(f):
            self.eff(node.cleanup, f)

    def assign_Catch(self, node: ir.Catch, f: PyFn, target: str) -> None:
        tag = self.stable(self.val(node.tag, f), f)
        f.emit("try:")
        with self.sub(f):
            self.assign(node.body, f, target)
        e = f.tmp()
        f.emit(f"except _TH as {e}:")
        with self.sub(f):
            f.emit(f"if not _eq({e}.tag, {tag}): raise")
            f.emit(f"{target} = {e}.value")

    def val_Throw(self, node: ir.Throw, f: PyFn) -> str:
        tag, value = self.args([node.tag, node.value], f)
        f.emit(f"raise _TH({tag}, {value})")
        return "NIL"

    def assign_HandlerCase(self, node: ir.HandlerCase, f: PyFn, target: str) -> None:
        f.emit("try:")
        with self.sub(f):
            self.assign(node.form, f, target)
        e = f.tmp()
        f.emit(f"except _ERRORS as {e}:")
        with self.sub(f):
            cond = f.tmp()
            f.emit(f"{cond} = _condition({e})")
            first = True
            for spec, var, body in node.clauses:
                f.emit(f"{'if' if first else 'elif'} _handles({self.names.constant(spec)}, {cond}):")
                first = False
                with self.sub(f):
                    if var is not None:
                        self.bind_var(var, cond, f)
                    self.assign(body, f, target)
            f.emit("else: raise")

    # -- multiple values ------------------------------------------------------------------------------------------
    def val_Values(self, node: ir.Values, f: PyFn) -> str:
        if not node.args:
            return "NIL"
        args = self.args(node.args, f)
        if len(args) == 1:
            return args[0]
        return f"({', '.join(args)})[0]"

    def assign_MVBind(self, node: ir.MVBind, f: PyFn, target: str) -> None:
        self._mvbind(node, f, lambda: self.assign(node.body, f, target))

    def ret_MVBind(self, node: ir.MVBind, f: PyFn) -> None:
        self._mvbind(node, f, lambda: self.ret(node.body, f))

    def _mvbind(self, node: ir.MVBind, f: PyFn, body: Callable[[], None]) -> None:
        values = self.mvval(node.form, f)
        temps = [f.tmp() for _ in node.vars]
        if temps:
            f.emit(f"{', '.join(temps)}{',' if len(temps) == 1 else ''} = _mvpad({values}, {len(temps)})")
        elif not _simple(values):
            f.emit(values)
        let = ir.Let([(v, _Raw(t)) for v, t in zip(node.vars, temps)], _Body(body), False)
        self._let(let, f, lambda b: b.run())  # type: ignore[attr-defined]

    def val_MVList(self, node: ir.MVList, f: PyFn) -> str:
        return f"_tolist({self.mvval(node.form, f)})"

    def val__Raw(self, node: _Raw, f: PyFn) -> str:
        return node.code


class _Raw(ir.Node):
    """A Python expression already generated (internal)."""

    def __init__(self, code: str) -> None:
        self.code = code
        self.pos = None


class _Body(ir.Node):
    def __init__(self, run: Callable[[], None]) -> None:
        self.run = run
        self.pos = None


@contextmanager
def _at(node: ir.Node, f: PyFn) -> Iterator[None]:
    """NODE's position is the one F's lines get while NODE is compiled."""
    saved = f.pos
    if node.pos is not None:
        f.pos = node.pos
    try:
        yield
    finally:
        f.pos = saved


class _Indent:
    def __init__(self, f: PyFn) -> None:
        self.f = f

    def __enter__(self) -> None:
        self.f.indent += 1

    def __exit__(self, *exc: object) -> None:
        self.f.indent -= 1


# -- inline expansions of the hottest builtins ---------------------------------------------------------

def _two(gen: Gen, node: ir.Call, f: PyFn) -> tuple[str, str] | None:
    if len(node.args) != 2:
        return None
    a, b = gen.args(node.args, f)
    return gen.stable(a, f), gen.stable(b, f)


def _inline_arith(op: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    pyop, fn = _ARITH[op]

    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        if len(node.args) == 1 and op == "-":
            (a,) = gen.args(node.args, f)
            a = gen.stable(a, f)
            return f"(-{a} if _type({a}) is _int else _sub2(0, {a}) if _type({a}) not in _FLOATS else _type({a})(-{a}))"
        if len(node.args) < 2:
            return None
        # int op int is the only way to an int result: check the result, not both operands
        # (a Python TypeError from other operands is reported as a Lisp type error)
        exprs = gen.args(node.args, f)
        acc = gen.stable(exprs[0], f)
        for e in exprs[1:]:
            b = gen.stable(e, f)
            t = f.tmp()
            expr = f"({t} if _type({t} := {acc} {pyop} {b}) is _int else _{fn}({acc}, {b}))"
            acc = gen.stable(expr, f) if e is not exprs[-1] else expr
        return acc

    return inline


def _inline_incr(pyop: str, fn: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        if len(node.args) != 1:
            return None
        (a,) = gen.args(node.args, f)
        a = gen.stable(a, f)
        t = f.tmp()
        return f"({t} if _type({t} := {a} {pyop} 1) is _int else _{fn}({a}, 1))"

    return inline


def _inline_compare(op: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        ab = _two(gen, node, f)
        if ab is None:
            return None
        return gen._compare_expr(op, *ab)

    return inline


def _value_of_test(test: Callable[[Gen, ir.Call, PyFn], str | None]) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        e = test(gen, node, f)
        return None if e is None else f"(T if {e} else NIL)"

    return inline


def _inline_type_test(name: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    pattern = _TYPE_TESTS[name]

    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        if len(node.args) != 1:
            return None
        (a,) = gen.args(node.args, f)
        a = gen.named(a, f)
        if pattern.count("{0}") > 1:
            a = gen.stable(a, f)
        return pattern.format(a)

    return inline


def _inline_not(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
    if len(node.args) != 1:
        return None
    return f"not ({gen.test(node.args[0], f)})"


def _inline_eq(fn: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        if len(node.args) != 2:
            return None
        a, b = gen.args(node.args, f)
        return f"_{fn}({a}, {b})"

    return inline


def _inline_accessor(field_name: str, fallback: str) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        if len(node.args) != 1:
            return None
        (a,) = gen.args(node.args, f)
        if not re.match(r"[a-z]", a):
            return f"{fallback}({a})"
        a = gen.stable(a, f)
        return f"({a}.{field_name} if _type({a}) is Cons else {fallback}({a}))"

    return inline


def _inline_direct(by_arity: dict[int, str]) -> Callable[[Gen, ir.Call, PyFn], str | None]:
    def inline(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
        name = by_arity.get(len(node.args))
        if name is None:
            return None
        return f"{name}({', '.join(gen.args(node.args, f))})"

    return inline


def _inline_aref(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
    if not 2 <= len(node.args) <= 3:
        return None
    var = gen.shadowed(node.args[0], f)
    if var is None:
        return f"{'_aref1' if len(node.args) == 2 else '_aref2'}({', '.join(gen.args(node.args, f))})"
    v = var.py
    idx = [gen.stable(e, f) for e in gen.args(node.args[1:], f)]
    if len(idx) == 1:
        (i,) = idx
        return f"({v}a[{i}] if {i} >= 0 else _aref1({v}, {i}))"
    i, j = idx
    row = gen.row_of(node, var)
    if row is not None:
        return f"({row}[{j}] if {j} >= 0 else _aref2({v}, {i}, {j}))"
    return f"({v}b[{i}][{j}] if ({i} | {j}) >= 0 else _aref2({v}, {i}, {j}))"


def _inline_cons(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
    if len(node.args) != 2:
        return None
    return f"_kons({', '.join(gen.args(node.args, f))})"


def _inline_zerop(gen: Gen, node: ir.Call, f: PyFn) -> str | None:
    if len(node.args) != 1:
        return None
    (a,) = gen.args(node.args, f)
    a = gen.stable(a, f)
    return f"({a} == 0 if _type({a}) is _int else _truthy(_zerop({a})))"


_INLINE_TEST: dict[str, Callable[[Gen, ir.Call, PyFn], str | None]] = {
    **{op: _inline_compare(op) for op in _COMPARE},
    **{name: _inline_type_test(name) for name in _TYPE_TESTS},
    "NOT": _inline_not,
    "NULL": _inline_not,
    "EQ": _inline_eq("eq"),
    "EQL": _inline_eq("eql"),
    "EQUAL": _inline_eq("equal"),
    "ZEROP": _inline_zerop,
}

_INLINE: dict[str, Callable[[Gen, ir.Call, PyFn], str | None]] = {
    "+": _inline_arith("+"),
    "-": _inline_arith("-"),
    "*": _inline_direct({2: "_mul2"}),
    "1+": _inline_incr("+", "add2"),
    "1-": _inline_incr("-", "sub2"),
    "CAR": _inline_accessor("car", "_car"),
    "FIRST": _inline_accessor("car", "_car"),
    "CDR": _inline_accessor("cdr", "_cdr"),
    "REST": _inline_accessor("cdr", "_cdr"),
    "CONS": _inline_cons,
    "AREF": _inline_aref,
    "SVREF": _inline_aref,
    "(SETF AREF)": _inline_direct({3: "_aset1", 4: "_aset2"}),
    "(SETF SVREF)": _inline_direct({3: "_aset1"}),
    "GETHASH": _inline_direct({2: "_gethash", 3: "_gethash"}),
    **{name: _value_of_test(t) for name, t in _INLINE_TEST.items() if name not in ("NOT", "NULL")},
    "NOT": lambda gen, node, f: None if len(node.args) != 1 else
    f"(T if {gen.named(gen.val(node.args[0], f), f)} is NIL else NIL)",
    "NULL": lambda gen, node, f: None if len(node.args) != 1 else
    f"(T if {gen.named(gen.val(node.args[0], f), f)} is NIL else NIL)",
}


# -- which variables hold arrays worth keeping in locals ----------------------------------------------

_ARRAY_OPS = ("AREF", "SVREF", "(SETF AREF)", "(SETF SVREF)")


def _array_variables(root: ir.Node) -> set[ir.Var]:
    """Variables never assigned that their own function indexes with aref/svref."""
    out: set[ir.Var] = set()
    stack: list[tuple[Any, ir.FnInfo | None]] = [(root, None)]
    while stack:
        node, fn = stack.pop()
        if isinstance(node, ir.Lambda):
            fn = node.fn
        elif isinstance(node, ir.Call) and node.name in _ARRAY_OPS and node.builtin and node.args:
            first = node.args[0]
            if isinstance(first, ir.Ref) and not first.var.assigned and (fn is None or first.var.fn is fn):
                out.add(first.var)
        stack.extend((c, fn) for c in ir.children(node))
    return out


# -- assembling a chunk ------------------------------------------------------------------------------

def _fill_empty_blocks(lines: list[tuple[int, str, Any]]) -> list[tuple[int, str, Any]]:
    """Put ``pass`` in every block header left without a body (a constant's effect is nothing)."""
    out: list[tuple[int, str, Any]] = []
    for k, (indent, text, pos) in enumerate(lines):
        out.append((indent, text, pos))
        if text.endswith(":") and (k + 1 == len(lines) or lines[k + 1][0] <= indent):
            out.append((indent + 1, "pass", pos))
    return out


def _assemble(gen: Gen, entry: str, params: str, body: PyFn) -> tuple[str, dict[int, Any]]:
    lines = _fill_empty_blocks(list(gen.module) + gen._def_lines(entry, params, body))
    text = []
    where: dict[int, Any] = {}
    for n, (indent, line, pos) in enumerate(lines, start=1):
        text.append("    " * indent + line)
        where[n] = pos
    return "\n".join(text) + "\n", where


def _chunk(gen: Gen, entry: str, params: str, body: PyFn, filename: str) -> Chunk:
    source, where = _assemble(gen, entry, params, body)
    code = compile(source, filename, "exec")
    return Chunk(code, entry, source, where, gen.builtins_used, gen.functions)


def generate_toplevel(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk running one top-level form (its entry takes no argument).

    TOP is the analyzer's function for code outside every lambda.
    """
    gen = Gen(names, names.fresh("chunk"), node)
    f = PyFn(gen, fninfo=top)
    f.pos = node.pos
    gen.ret(node, f)
    entry = names.fresh("E")
    return _chunk(gen, entry, "", f, f"<lisp:{entry}>")


def generate_expression(node: ir.Node, names: Names, top: ir.FnInfo | None = None) -> Chunk:
    """The chunk of a planner form (its entry takes no argument; bindings come from the run)."""
    return generate_toplevel(node, names, top)
