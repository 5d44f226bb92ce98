"""Programs compiled once, and the runs that start from them.

A :class:`LispProgram` holds what a domain's Lisp files define: their
top-level forms, read, checked by the sandbox and compiled once.  An
:class:`Interpreter` is one run of it: made for each planning run, it runs
those top-level forms in a fresh namespace (so every run starts from the
values its files define, however an earlier run changed them) and then
evaluates the planner's forms with :meth:`Interpreter.evaluate`.

The planner's forms (``call``, ``eval``, ``assign``) are compiled once per
form object, with their SHOP2 variables (``?x``) left as slots: evaluating
one with bindings gives what SHOP2 gives when it substitutes the bound
values into the form and evaluates it (a bound list is evaluated as a form,
a bound symbol as a variable).  Values cross to the planner as terms
(:func:`~.values.to_term`).
"""

from __future__ import annotations

import re
import sys
import threading
import types
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO, Any

from ..reader import SourceText
from ..terms import Dotted, LispString, SingleFloat, format_term
from . import analyzer as an
from .builtins import BUILTINS, instantiate
from .builtins import equality as eqmod
from .builtins import lists as listmod
from .builtins import numbers as nummod
from .builtins import tables as tabmod
from .builtins.common import items_of
from .builtins.control import Condition, spread
from .builtins.output import TraceStream
from .codegen import Chunk, Names, generate_expression, generate_toplevel
from .errors import (
    LispError,
    LispFuelError,
    LispMemoryLimit,
    LispProgramError,
    LispRuntimeError,
    LispSandboxError,
    Where,
)
from .fuel import Fuel, Limits, running
from .reader import read_program
from .runtime import UNSUPPLIED, BlockExit, PlannerView, Runtime, ThrowExit, Trace
from .sandbox import refusal
from .values import NIL, Cons, HashTable, LispArray, T, copy_literal, from_term, lisp_list, to_term

__all__ = ["LispProgram", "Interpreter"]

_CONDITION_PARENTS = {
    "SIMPLE-ERROR": "ERROR", "TYPE-ERROR": "ERROR", "SIMPLE-TYPE-ERROR": "TYPE-ERROR",
    "DIVISION-BY-ZERO": "ARITHMETIC-ERROR", "ARITHMETIC-ERROR": "ERROR", "UNBOUND-VARIABLE": "CELL-ERROR",
    "UNDEFINED-FUNCTION": "CELL-ERROR", "CELL-ERROR": "ERROR", "PROGRAM-ERROR": "ERROR",
    "CONTROL-ERROR": "ERROR", "ERROR": "SERIOUS-CONDITION", "SERIOUS-CONDITION": "CONDITION",
    "SIMPLE-CONDITION": "CONDITION", "WARNING": "CONDITION",
}

RECURSION_LIMIT = 8000
"""How deep Lisp calls may nest (one Python frame each; Python's own default is 1000).

Raised for the process when this module is imported (never lowered).  Calls
between compiled Lisp functions use no C stack on Python 3.11, so this is
safe in threads with the default stack; SBCL's default stack allows a
similar depth.
"""

if sys.getrecursionlimit() < RECURSION_LIMIT:
    sys.setrecursionlimit(RECURSION_LIMIT)

_PY_ERRORS = (TypeError, AttributeError, NameError, IndexError, KeyError, ValueError, ZeroDivisionError,
              OverflowError, UnboundLocalError)


PRINTER_SPECIALS = ("*PRINT-PRETTY*", "*PRINT-CIRCLE*", "*PRINT-ESCAPE*", "*PRINT-BASE*", "*PRINT-RADIX*",
                    "*PRINT-LENGTH*", "*PRINT-LEVEL*", "*PRINT-CASE*")
"""The printer variables every run defines (special, as in COMMON-LISP: the printer reads *PRINT-CIRCLE*)."""


def _prescan(form: Any, out: set[str]) -> None:
    """Names the forms define with defun (so calls compiled before the definition find it)."""
    stack = [form]
    while stack:
        x = stack.pop()
        if type(x) is tuple and x:
            if x[0] == "QUOTE":
                continue
            if x[0] == "DEFUN" and len(x) > 1 and type(x[1]) is str:
                out.add(x[1])
            stack.extend(e for e in x if type(e) is tuple)


class LispProgram:
    """The Lisp definitions of a domain's files, compiled once.

    Runs of one program may go on in several threads at once (each
    :class:`Interpreter` belongs to one thread); compiling, which extends the
    program's tables, holds the program's lock.
    """

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self.tables = an.Tables()
        self.tables.specials.update(PRINTER_SPECIALS)  # COMMON-LISP's: a let of one binds it dynamically
        self.names = Names()
        self.toplevel: list[Chunk] = []
        self.chunks: dict[str, Chunk] = {}
        self.overrides: dict[str, Callable[..., Any]] = {}
        self._expressions: dict[int, tuple[Any, Chunk]] = {}
        self._term_forms: dict[Any, Chunk] = {}

    @classmethod
    def from_files(cls, paths: Iterable[str | Path]) -> LispProgram:
        program = cls()
        for p in paths:
            program.load_file(p)
        return program

    # -- loading -------------------------------------------------------------------------------
    def load_file(self, path: str | Path) -> None:
        """Read, check and compile a Lisp file (errors name the file, line and column)."""
        p = Path(path)
        self.load_text(p.read_text(encoding="utf-8"), str(path))

    def load_text(self, text: str, filename: str = "<string>") -> None:
        source = read_program(text, filename)
        self.load_forms(source.forms, source)

    def load_forms(self, forms: Iterable[Any], source: SourceText | None = None) -> None:
        """Compile top-level FORMS (e.g. the defuns of a domain file read by :mod:`shop.reader`)."""
        forms = list(forms)
        with self._lock:
            for form in forms:
                _prescan(form, self.tables.functions)
            analyzer = an.Analyzer(self.tables, source)
            for form in forms:
                node = analyzer.toplevel(form)
                self._add(generate_toplevel(node, self.names, analyzer.toplevel_fn), self.toplevel)

    def _add(self, chunk: Chunk, into: list[Chunk] | None) -> Chunk:
        self.chunks[chunk.code.co_filename] = chunk
        if into is not None:
            into.append(chunk)
        return chunk

    def register_function(self, name: str, fn: Callable[..., Any]) -> None:
        """A Python override of the Lisp function NAME (terms in, a term out).

        It wins over a ``defun`` of the same name in the program's files.
        """
        name = name.upper()
        b = BUILTINS.get(name)
        if b is not None and b.standard:
            raise LispProgramError(f"{name} is a COMMON-LISP function and cannot be overridden")
        with self._lock:
            self.tables.functions.add(name)
            self.overrides[name] = fn

    def expression(self, form: Any, source: SourceText | None = None) -> Chunk:
        """The compiled chunk of a planner form (cached per form object)."""
        cached = self._expressions.get(id(form))
        if cached is not None and cached[0] is form:
            return cached[1]
        with self._lock:
            analyzer = an.Analyzer(self.tables, source, splice=True)
            node = analyzer.expression(form)
            chunk = self._add(generate_expression(node, self.names, analyzer.toplevel_fn), None)
            if len(self._expressions) > 100_000:
                self._expressions.clear()
            self._expressions[id(form)] = (form, chunk)
        return chunk

    def term_form(self, term: Any) -> Chunk:
        """The chunk of a term evaluated as a form (a bound value SHOP2 substitutes into one)."""
        try:
            cached = self._term_forms.get(term)
        except TypeError:
            cached = None
        if cached is not None:
            return cached
        with self._lock:
            analyzer = an.Analyzer(self.tables)
            node = analyzer.expression(term)
            chunk = self._add(generate_expression(node, self.names, analyzer.toplevel_fn), None)
        try:
            if len(self._term_forms) > 10_000:
                self._term_forms.clear()
            self._term_forms[term] = chunk
        except TypeError:
            pass
        return chunk

    def interpreter(self, *, limits: Limits | None = None, trace: IO[str] | Callable[[str], None] | None = None,
                    view: PlannerView | None = None) -> Interpreter:
        """A fresh run: the files' top-level forms run again from the start."""
        return Interpreter(self, limits=limits, trace=trace, view=view)


class Interpreter:
    """One run of a :class:`LispProgram`: its values, its fuel, its trace.

    ``limits`` bound the run (deadline, cancel event, memory cap per
    evaluation); ``trace`` receives ``format t`` and the printers' output;
    ``view`` answers SHOP2's API functions (``query-current-state``...).
    """

    def __init__(self, program: LispProgram, *, limits: Limits | None = None,
                 trace: IO[str] | Callable[[str], None] | None = None, view: PlannerView | None = None) -> None:
        self.program = program
        self.ns: dict[str, Any] = {"__builtins__": {}}
        self.fuel = Fuel(limits or Limits(), self.ns, program.names.global_var("*PRINT-CIRCLE*"))
        self.trace = Trace(trace)
        self.view = view or PlannerView()
        self.rt = Runtime(self.fuel, self.trace, self.view, self.ns, self)
        self.bindings: Mapping[str, Any] | None = None
        self._loaded: set[str] = set()
        self._constants = 0  # how many of the program's constants the namespace holds
        self._function_values: dict[str, Callable[..., Any]] = {}
        self._setup()
        self._run_toplevel()

    # -- the namespace ---------------------------------------------------------------------------------
    def _setup(self) -> None:
        ns = self.ns
        rt = self.rt
        fuel = self.fuel

        def kons(a: Any, b: Any) -> Cons:
            fuel.cells += 1
            return Cons(a, b)

        ns.update({
            "NIL": NIL, "T": T, "Cons": Cons, "_U": UNSUPPLIED, "_type": type, "_int": int, "_str": str,
            "_LS": LispString, "_HT": HashTable, "_FT": types.FunctionType, "_FLOATS": (SingleFloat, float),
            "_tick": rt.tick, "_s": fuel.limits.check_every, "_CHK": fuel.limits.check_every,
            "_tickn": self._tick_loop, "_ashape": tabmod.array_shape, "_arow": tabmod.array_row,
            "_rt": rt, "_kons": kons, "_G": ns,
            "_add2": nummod.add2, "_sub2": nummod.sub2, "_mul2": nummod.mul2, "_lt2": nummod.lt2,
            "_gt2": nummod.gt2, "_le2": nummod.le2, "_ge2": nummod.ge2, "_num_eq2": nummod.num_eq2,
            "_car": listmod.car, "_cdr": listmod.cdr, "_aref1": tabmod.aref1, "_aref2": tabmod.aref2,
            "_aset1": tabmod.aset1, "_aset2": tabmod.aset2, "_gethash": tabmod.gethash,
            "_eq": eqmod.eq, "_eql": eqmod.eql, "_equal": eqmod.equal,
            "_zerop": BUILTINS["ZEROP"].fn, "_truthy": lambda x: x is not NIL,
            "_fn": rt.function, "_items": lambda x: items_of(x, "apply"), "_range": _range,
            "_vitems": _vector_items, "_hitems": _hash_items, "_repeat": _repeat, "_iter": iter, "_next": next,
            "_tolist": self._tolist, "_keys": _parse_keys, "_mvpad": _mvpad, "_chain": self._chain,
            "_spl": self._splice, "_sd": self._splice_data, "_Tag": object, "_BX": BlockExit, "_TH": ThrowExit,
            "_ERRORS": (LispRuntimeError, *_PY_ERRORS), "_condition": self._condition, "_handles": _handles,
            "_spread": spread,
        })
        for name in ("*STANDARD-OUTPUT*", "*TRACE-OUTPUT*", "*ERROR-OUTPUT*"):
            ns[self.program.names.global_var(name)] = TraceStream(name)
        for name, value in (("*PRINT-PRETTY*", T), ("*PRINT-CIRCLE*", NIL), ("*PRINT-ESCAPE*", T),
                            ("*PRINT-BASE*", 10), ("*PRINT-RADIX*", NIL), ("*PRINT-LENGTH*", NIL),
                            ("*PRINT-LEVEL*", NIL), ("*PRINT-CASE*", ":UPCASE")):
            ns[self.program.names.global_var(name)] = value

    def _install(self, chunk: Chunk) -> None:
        """Define CHUNK's functions and the builtins it calls in the namespace."""
        ns = self.ns
        names = self.program.names
        for name in chunk.builtins:
            b = BUILTINS[name]
            i = names.index(name)
            if f"b{i}" in ns:
                continue
            ns[f"b{i}"] = instantiate(b, self.rt)
            if b.needs_rt:
                ns[f"w{i}"] = b.fn
            if b.mv is not None:
                ns[f"x{i}"] = instantiate(b, self.rt, multiple=True)
        constants = names.constants
        for i in range(self._constants, len(constants)):  # constants are only ever appended
            value = constants[i]
            ns[f"k{i}"] = copy_literal(value) if type(value) in (Cons, LispArray) else value
        self._constants = len(constants)
        exec(chunk.code, ns)  # noqa: S102 - generated code: our names and a table of constants only
        self._loaded.add(chunk.entry)

    def _entry(self, chunk: Chunk) -> Callable[[], Any]:
        if chunk.entry not in self._loaded:
            self._install(chunk)
        return self.ns[chunk.entry]  # type: ignore[no-any-return]

    def _run_toplevel(self) -> None:
        for chunk in self.program.toplevel:
            self._run(self._entry(chunk))
        names = self.program.names
        for name, b in BUILTINS.items():
            if not b.standard and name not in self.program.tables.functions:
                i = names.index(name)
                fn = instantiate(b, self.rt)
                self.ns.setdefault(f"f{i}", fn)
                self.ns.setdefault(f"m{i}", _single_valued(fn))
        for name, pyfn in self.program.overrides.items():
            i = names.index(name)
            names.function(name)
            fn = _override(name, pyfn)
            self.ns[f"f{i}"] = fn
            self.ns[f"m{i}"] = _single_valued(fn)

    # -- what the runtime asks ---------------------------------------------------------------------------
    def function(self, name: str) -> Callable[..., Any] | None:
        """The function the symbol NAME names in this run (None when undefined)."""
        i = self.program.names.symbols.get(name)
        if i is not None:
            fn = self.ns.get(f"f{i}")
            if fn is not None:
                return fn  # type: ignore[no-any-return]
        b = BUILTINS.get(name)
        if b is None or name.startswith("(") or name.startswith("%"):
            return None
        fn = self._function_values.get(name)
        if fn is None:
            fn = self._function_values[name] = instantiate(b, self.rt)
        return fn

    def variable(self, name: str) -> tuple[bool, Any]:
        i = self.program.names.symbols.get(name)
        if i is None or f"g{i}" not in self.ns:
            if name in an.CONSTANTS:
                return True, an.CONSTANTS[name]
            return False, NIL
        return True, self.ns[f"g{i}"]

    def refused(self, name: str) -> str | None:
        return refusal(name)

    def _tick_loop(self) -> int:
        self.fuel.tick()
        return self.fuel.limits.check_every

    def _tolist(self, items: tuple[Any, ...]) -> Any:
        self.fuel.cells += len(items)
        return lisp_list(items)

    def _chain(self, value: Any, copy: bool) -> tuple[Cons, Cons] | None:
        if value == () and type(value) is tuple:
            return None
        if type(value) is not Cons:
            raise LispRuntimeError(f"loop append/nconc: expected a list, found {format_term(to_term(value))}")
        if copy:
            value = listmod.copy_list(self.rt, value)
        last = value
        while type(last.cdr) is Cons:
            last = last.cdr
        return value, last

    def _condition(self, e: BaseException) -> Condition:
        cond = getattr(e, "condition", None)
        if isinstance(cond, Condition):
            return cond
        err = e if isinstance(e, LispRuntimeError) else self._translate(e)
        return Condition(err.condition_type, err.reason)

    # -- splicing SHOP2 variables ---------------------------------------------------------------------------
    def _splice(self, name: str) -> Any:
        b = self.bindings
        if b is None or name not in b:
            raise LispRuntimeError(f"the variable {name} is unbound (a SHOP2 variable without a binding)")
        return self.eval_term(b[name])

    def eval_term(self, value: Any) -> Any:
        """VALUE (a term) evaluated as SHOP2 evaluates what it substituted into a form."""
        t = type(value)
        if t is tuple:
            if not value:
                return NIL
            return self._run(self._entry(self.program.term_form(value)))
        if t is str:
            return self.rt.symbol_value(value, "")
        if t is Dotted:
            raise LispRuntimeError(f"a dotted list is not a form: {format_term(value)}")
        return from_term(value)

    def _splice_data(self, template: Any) -> Any:
        b = self.bindings or {}

        def walk(x: Any) -> Any:
            t = type(x)
            if t is str:
                return b.get(x, x) if x.startswith("?") else x
            if t is tuple:
                return tuple(walk(e) for e in x)
            if t is Dotted:
                return Dotted(tuple(walk(e) for e in x.items), walk(x.tail))
            return x

        from .values import literal_value

        return literal_value(walk(template)) if type(template) in (tuple, Dotted) else from_term(walk(template))

    # -- running ------------------------------------------------------------------------------------------
    def _run(self, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            with running(self.fuel):
                return fn(*args)
        except LispError as e:
            raise self._locate(e, e.__traceback__) from None
        except BlockExit:
            raise self._locate(LispRuntimeError("return-from a block that is no longer active"),
                               sys.exc_info()[2]) from None
        except ThrowExit as e:
            raise self._locate(LispRuntimeError(f"throw to the tag {format_term(to_term(e.tag))}: no catch is "
                                                "active"), sys.exc_info()[2]) from None
        except RecursionError:
            raise self._locate(LispRuntimeError("control stack exhausted: the recursion is too deep"),
                               sys.exc_info()[2]) from None
        except MemoryError:
            raise LispMemoryLimit("out of memory while running Lisp code") from None
        except _PY_ERRORS as e:
            raise self._locate(self._translate(e), e.__traceback__) from None

    def _translate(self, e: BaseException) -> LispRuntimeError:
        described = self.program.names.described
        if isinstance(e, NameError):
            name = getattr(e, "name", None) or ""
            what = described.get(name, "")
            if what.startswith("function "):
                return LispRuntimeError(f"the function {what[9:]} is undefined", condition_type="UNDEFINED-FUNCTION")
            if what.startswith("variable "):
                return LispRuntimeError(f"the variable {what[9:]} is unbound", condition_type="UNBOUND-VARIABLE")
        text = str(e)
        if isinstance(e, TypeError) and ("positional argument" in text or "takes" in text):
            m = re.match(r"([A-Za-z]\d+)\(\)", text)
            name = described.get(m.group(1), "a function").replace("function ", "") if m else "a function"
            return LispRuntimeError(f"invalid number of arguments calling {name}", condition_type="PROGRAM-ERROR")
        if isinstance(e, ZeroDivisionError):
            return LispRuntimeError("division by zero", condition_type="DIVISION-BY-ZERO")
        if isinstance(e, TypeError) and ("unsupported operand" in text or "can only concatenate" in text):
            m = re.search(r"for ([^:]+):", text)
            op = m.group(1).strip() if m else "+"
            return LispRuntimeError(f"{op}: expected numbers", condition_type="TYPE-ERROR")
        if isinstance(e, IndexError):
            return LispRuntimeError("aref: a subscript is out of bounds", condition_type="TYPE-ERROR")
        if "indices must be integers" in text or "unsupported operand type(s) for |" in text or (
                "'>=' not supported" in text and "and 'int'" in text):
            return LispRuntimeError("aref: expected integer subscripts", condition_type="TYPE-ERROR")
        return LispRuntimeError(f"type error: {text}", condition_type="TYPE-ERROR")

    def _locate(self, err: LispError, tb: Any) -> LispError:
        """Give ERR the position of the innermost Lisp form the traceback passed through."""
        where: tuple[Where, Any] | None = None
        fname = None
        while tb is not None:
            code = tb.tb_frame.f_code
            chunk = self.program.chunks.get(code.co_filename)
            if chunk is not None:
                pos = chunk.lines.get(tb.tb_lineno)
                if pos is not None:
                    where = pos
                fname = self.program.names.described.get(code.co_name, fname)
            tb = tb.tb_next
        if where is not None:
            err.located(where[0], an.form_text(where[1]))
        if fname is not None and " in function " not in err.reason and fname.startswith("function "):
            err.reason += f" (in {fname})"
            err.args = (err._text(),)
        return err

    # -- the planner's entry points ----------------------------------------------------------------------
    def evaluate(self, form: Any, bindings: Mapping[str, Any] | None = None, *,
                 source: SourceText | None = None, view: PlannerView | None = None) -> Any:
        """Evaluate FORM (a term) with SHOP2 variables bound to BINDINGS (terms); return a term.

        As SHOP2 does, a binding's value takes the variable's place in the
        form: a number, string or keyword is itself, a symbol is read as a
        variable, a list is evaluated as a form; a quoted variable ``'?x``
        is the value itself.  Errors are :class:`~.errors.LispError`.
        """
        chunk = self.program.expression(form, source)
        entry = self._entry(chunk)
        saved_bindings, saved_view = self.bindings, self.rt.view
        self.bindings = bindings
        if view is not None:
            self.rt.view = view
        self.fuel.reset_allocations()
        try:
            return self._run(_as_term, entry)
        finally:
            self.bindings = saved_bindings
            self.rt.view = saved_view

    def call(self, name: str, *args: Any) -> Any:
        """Call the function NAME with ARGS (terms); return a term."""
        fn = self.function(name.upper())
        if fn is None:
            raise LispRuntimeError(f"the function {name.upper()} is undefined")
        self.fuel.reset_allocations()
        return self._run(_as_term, fn, *[from_term(a) for a in args])

    def value(self, name: str) -> Any:
        """The value of the global variable NAME, as a term."""
        found, v = self.variable(name.upper())
        if not found:
            raise LispRuntimeError(f"the variable {name.upper()} is unbound")
        return to_term(v)

    def register_function(self, name: str, fn: Callable[..., Any]) -> None:
        """A Python override for this run only."""
        name = name.upper()
        b = BUILTINS.get(name)
        if b is not None and b.standard:
            raise LispProgramError(f"{name} is a COMMON-LISP function and cannot be overridden")
        names = self.program.names
        names.function(name)
        i = names.index(name)
        wrapped = _override(name, fn)
        self.ns[f"f{i}"] = wrapped
        self.ns[f"m{i}"] = _single_valued(wrapped)


def _as_term(fn: Callable[..., Any], *args: Any) -> Any:
    """FN's value as a term, converted while the run's fuel still bounds the walk (it may be circular)."""
    return to_term(fn(*args))


def _override(name: str, pyfn: Callable[..., Any]) -> Callable[..., Any]:
    def call(*args: Any) -> Any:
        return from_term(pyfn(*[to_term(a) for a in args]))

    call.lisp_name = name  # type: ignore[attr-defined]
    return call


def _single_valued(fn: Callable[..., Any]) -> Callable[..., tuple[Any, ...]]:
    def call(*args: Any) -> tuple[Any, ...]:
        return (fn(*args),)

    return call


def _mvpad(values: tuple[Any, ...], n: int) -> tuple[Any, ...]:
    if len(values) == n:
        return values
    if len(values) > n:
        return values[:n]
    return values + (NIL,) * (n - len(values))


def _parse_keys(args: tuple[Any, ...], names: tuple[str, ...], allow_other: bool) -> list[Any]:
    if len(args) % 2:
        raise LispRuntimeError("odd number of keyword arguments")
    out = [UNSUPPLIED] * len(names)
    index = {k: i for i, k in enumerate(names)}
    allow = allow_other
    for i in range(0, len(args), 2):
        if args[i] == ":ALLOW-OTHER-KEYS" and args[i + 1] != ():
            allow = True
    for i in range(0, len(args), 2):
        k = args[i]
        j = index.get(k) if type(k) is str else None
        if j is None:
            if allow or k == ":ALLOW-OTHER-KEYS":
                continue
            raise LispRuntimeError(f"unknown keyword argument {format_term(to_term(k))}; expected one of "
                                   + " ".join(names))
        if out[j] is UNSUPPLIED:
            out[j] = args[i + 1]
    return out


def _range(start: Any, end: Any, step: Any, op: int) -> Iterable[Any]:
    """The values of a counting loop: a range for integers, a generator otherwise."""
    if type(start) is int and type(end) is int and type(step) is int:
        if op == 0:
            return range(start, end, step) if step > 0 else _general_range(start, end, step, op)
        if op == 1:
            return range(start, end + 1, step) if step > 0 else _general_range(start, end, step, op)
        if op == 2:
            return range(start, end, step) if step < 0 else _general_range(start, end, step, op)
        return range(start, end - 1, step) if step < 0 else _general_range(start, end, step, op)
    return _general_range(start, end, step, op)


def _general_range(start: Any, end: Any, step: Any, op: int) -> Iterable[Any]:
    tests = (nummod.lt2, nummod.le2, nummod.gt2, nummod.ge2)
    test = tests[op]
    x = start
    while test(x, end):
        yield x
        x = nummod.add2(x, step)


def _vector_items(v: Any) -> list[Any]:
    if type(v) is LispArray and len(v.dims) == 1:
        return v.active()[:]
    if type(v) is LispString:
        from .values import Character

        return [Character(c) for c in v]
    raise LispRuntimeError(f"loop across: expected a vector, found {format_term(to_term(v))}")


def _hash_items(h: Any) -> list[tuple[Any, Any]]:
    if type(h) is HashTable:
        return h.items()
    raise LispRuntimeError(f"loop hash-keys: expected a hash table, found {format_term(to_term(h))}")


def _repeat(n: Any) -> range:
    if type(n) is int:
        return range(n)
    nummod.check_number(n, "loop repeat")
    import math

    return range(math.ceil(n))


def _handles(spec: Any, cond: Condition) -> bool:
    if spec in ("T", "CONDITION"):
        return True
    kind: str | None = cond.type_name
    while kind is not None:
        if kind == spec:
            return True
        kind = _CONDITION_PARENTS.get(kind)
    return spec in ("ERROR", "SERIOUS-CONDITION") and cond.type_name not in _CONDITION_PARENTS and \
        cond.type_name != "WARNING"


# The fuel and sandbox errors are never handled by the program's handler-case.
assert not issubclass(LispFuelError, LispRuntimeError) and not issubclass(LispSandboxError, LispRuntimeError)
