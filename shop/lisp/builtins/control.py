"""Functions about functions, values, symbols, types and conditions."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from ...terms import LispString, SingleFloat
from ..errors import LispRuntimeError, LispUserError
from ..fuel import charge
from ..printer import brief_string
from ..runtime import Runtime
from ..values import NIL, Character, Cons, Gensym, HashTable, LispArray, Struct, T, lisp_list
from .common import items_of, type_error
from .formatter import format_to_string
from .registry import builtin

__all__ = ["Condition", "typep", "signal_error"]


class Condition:
    """A condition object, as ``handler-case`` binds it and ``error`` signals it."""

    __slots__ = ("type_name", "message")

    def __init__(self, type_name: str, message: str) -> None:
        self.type_name = type_name
        self.message = message

    def __str__(self) -> str:
        return self.message

    __repr__ = __str__


@builtin("FUNCALL", rt=True)
def funcall(rt: Runtime, fn: Any, *args: Any) -> Any:
    return rt.function(fn, "funcall")(*args)


def spread(args: tuple[Any, ...]) -> list[Any]:
    """APPLY's arguments: all but the last, then the elements of the last."""
    if not args:
        raise LispRuntimeError("apply: expected a list of arguments")
    return [*args[:-1], *items_of(args[-1], "apply")]


@builtin("APPLY", rt=True)
def apply(rt: Runtime, fn: Any, *args: Any) -> Any:
    return rt.function(fn, "apply")(*spread(args))


def values_mv(*args: Any) -> tuple[Any, ...]:
    return args


@builtin("VALUES", mv=values_mv)
def values(*args: Any) -> Any:
    return args[0] if args else NIL


def values_list_mv(x: Any) -> tuple[Any, ...]:
    return tuple(items_of(x, "values-list"))


@builtin("VALUES-LIST", mv=values_list_mv)
def values_list(x: Any) -> Any:
    items = items_of(x, "values-list")
    return items[0] if items else NIL


@builtin("IDENTITY")
def identity(x: Any) -> Any:
    return x


@builtin("CONSTANTLY")
def constantly(x: Any) -> Any:
    def always(*args: Any) -> Any:
        return x

    always.lisp_name = "CONSTANTLY"  # type: ignore[attr-defined]
    return always


@builtin("COMPLEMENT", rt=True)
def complement(rt: Runtime, fn: Any) -> Any:
    f = rt.function(fn, "complement")

    def negated(*args: Any) -> Any:
        r = f(*args)
        return T if r == () and type(r) is tuple else NIL

    negated.lisp_name = "COMPLEMENT"  # type: ignore[attr-defined]
    return negated


def _message(rt: Runtime, datum: Any, args: tuple[Any, ...], default_type: str) -> tuple[str, str]:
    if type(datum) is LispString:
        return default_type, format_to_string(datum, list(args))
    if type(datum) is Condition:
        return datum.type_name, datum.message
    if type(datum) is str:
        opts = dict(zip(args[::2], args[1::2]))
        control = opts.get(":FORMAT-CONTROL")
        if type(control) is LispString:
            fargs = items_of(opts.get(":FORMAT-ARGUMENTS", NIL), "error")
            return datum, format_to_string(control, fargs)
        return datum, f"condition of type {datum} was signalled"
    raise type_error("error", "a format control string, a condition type or a condition", datum)


def signal_error(type_name: str, message: str) -> LispUserError:
    err = LispUserError(message)
    err.condition = Condition(type_name, message)  # type: ignore[attr-defined]
    return err


@builtin("ERROR", rt=True)
def error(rt: Runtime, datum: Any, *args: Any) -> Any:
    type_name, message = _message(rt, datum, args, "SIMPLE-ERROR")
    raise signal_error(type_name, message)


@builtin("CERROR", rt=True)
def cerror(rt: Runtime, continue_string: Any, datum: Any, *args: Any) -> Any:
    return error(rt, datum, *args)


@builtin("WARN", rt=True)
def warn(rt: Runtime, datum: Any, *args: Any) -> Any:
    _, message = _message(rt, datum, args, "SIMPLE-WARNING")
    rt.trace.fresh_line()
    rt.trace.write(f"WARNING: {message}\n")
    return NIL


@builtin("MAKE-CONDITION", rt=True)
def make_condition(rt: Runtime, type_name: Any, *args: Any) -> Condition:
    name, message = _message(rt, type_name, args, "SIMPLE-ERROR")
    return Condition(name, message)


@builtin("GENSYM", rt=True)
def gensym(rt: Runtime, prefix: Any = None) -> Gensym:
    rt.gensyms += 1
    head = str(prefix) if type(prefix) is LispString else "G"
    rt.fuel.charge(len(head) + 64, "gensym")
    return Gensym(f"{head}{rt.gensyms}")


@builtin("MAKE-SYMBOL")
def make_symbol(name: Any) -> Gensym:
    if type(name) is not LispString:
        raise type_error("make-symbol", "a string", name)
    charge(len(name) + 64, "make-symbol")
    return Gensym(str(name))


@builtin("SYMBOL-VALUE", rt=True)
def symbol_value(rt: Runtime, sym: Any) -> Any:
    if type(sym) is not str:
        raise type_error("symbol-value", "a symbol", sym)
    return rt.symbol_value(sym, "symbol-value: ")


@builtin("BOUNDP", rt=True)
def boundp(rt: Runtime, sym: Any) -> Any:
    if type(sym) is not str:
        raise type_error("boundp", "a symbol", sym)
    return T if sym == "T" or sym.startswith(":") or rt.variable(sym)[0] else NIL


@builtin("SYMBOL-FUNCTION", "FDEFINITION", rt=True)
def symbol_function(rt: Runtime, sym: Any) -> Any:
    if type(sym) is not str:
        raise type_error("symbol-function", "a symbol", sym)
    return rt.function(sym, "symbol-function")


@builtin("FBOUNDP", rt=True)
def fboundp(rt: Runtime, sym: Any) -> Any:
    if type(sym) is not str:
        raise type_error("fboundp", "a symbol", sym)
    return T if rt.functions(sym) is not None else NIL


builtin("SYMBOLP")(lambda x: T if type(x) is str or type(x) is Gensym or (x == () and type(x) is tuple) else NIL)
builtin("KEYWORDP")(lambda x: T if type(x) is str and x.startswith(":") else NIL)
builtin("FUNCTIONP")(lambda x: T if callable(x) and type(x) not in (str, Condition) else NIL)


_FIXNUM = (-(1 << 62), (1 << 62) - 1)


def typep(x: Any, spec: Any) -> bool:
    """Whether X is of the type SPEC (the common type specifiers)."""
    if type(spec) is Cons:
        head, args = spec.car, items_of(spec.cdr, "typep")
        if head == "OR":
            return any(typep(x, s) for s in args)
        if head == "AND":
            return all(typep(x, s) for s in args)
        if head == "NOT":
            return not typep(x, args[0])
        if head == "MEMBER":
            from .equality import eql

            return any(eql(x, a) for a in args)
        if head == "EQL":
            from .equality import eql

            return eql(x, args[0])
        if head in ("INTEGER", "FLOAT", "REAL", "RATIONAL", "SINGLE-FLOAT", "DOUBLE-FLOAT", "NUMBER"):
            if not typep(x, head):
                return False
            lo = args[0] if args else "*"
            hi = args[1] if len(args) > 1 else "*"
            return _in_bound(x, lo, True) and _in_bound(x, hi, False)
        if head == "MOD":
            return type(x) is int and 0 <= x < args[0]
        if head in ("ARRAY", "SIMPLE-ARRAY", "VECTOR", "SIMPLE-VECTOR", "STRING", "SIMPLE-STRING"):
            return typep(x, head)
        raise LispRuntimeError(f"typep: the type specifier {brief_string(spec)} is not supported")
    t = type(x)
    simple = {
        "T": True,
        "NIL": False,
        "NULL": x == () and t is tuple,
        "SYMBOL": t is str or t is Gensym or (x == () and t is tuple),
        "KEYWORD": t is str and x.startswith(":"),
        "BOOLEAN": x == "T" or (x == () and t is tuple),
        "CONS": t is Cons,
        "LIST": t is Cons or (x == () and t is tuple),
        "ATOM": t is not Cons,
        "NUMBER": t in (int, Fraction, SingleFloat, float),
        "REAL": t in (int, Fraction, SingleFloat, float),
        "RATIONAL": t is int or t is Fraction,
        "INTEGER": t is int,
        "FIXNUM": t is int and _FIXNUM[0] <= x <= _FIXNUM[1],
        "BIGNUM": t is int and not _FIXNUM[0] <= x <= _FIXNUM[1],
        "RATIO": t is Fraction,
        "FLOAT": t is SingleFloat or t is float,
        "SINGLE-FLOAT": t is SingleFloat,
        "SHORT-FLOAT": t is SingleFloat,
        "DOUBLE-FLOAT": t is float,
        "LONG-FLOAT": t is float,
        "STRING": t is LispString,
        "SIMPLE-STRING": t is LispString,
        "CHARACTER": t is Character,
        "BASE-CHAR": t is Character,
        "STANDARD-CHAR": t is Character,
        "FUNCTION": callable(x) and t is not str,
        "HASH-TABLE": t is HashTable,
        "ARRAY": t is LispArray or t is LispString,
        "SIMPLE-ARRAY": t is LispArray or t is LispString,
        "VECTOR": (t is LispArray and len(x.dims) == 1) or t is LispString,
        "SIMPLE-VECTOR": t is LispArray and len(x.dims) == 1 and x.fill is None,
        "SEQUENCE": t is Cons or (x == () and t is tuple) or t is LispString
        or (t is LispArray and len(x.dims) == 1),
        "CONDITION": t is Condition,
        "ERROR": t is Condition,
        "STRUCTURE-OBJECT": t is Struct,
    }
    if type(spec) is tuple and spec == ():
        return False
    if t is Struct and spec == x.type_name:
        return True
    if spec not in simple:
        raise LispRuntimeError(f"typep: the type specifier {brief_string(spec)} is not supported")
    return bool(simple[spec])


def _in_bound(x: Any, bound: Any, lower: bool) -> bool:
    if bound == "*":
        return True
    if type(bound) is Cons:
        b = bound.car
        return bool(x > b) if lower else bool(x < b)
    return bool(x >= bound) if lower else bool(x <= bound)


@builtin("TYPEP")
def lisp_typep(x: Any, spec: Any, env: Any = NIL) -> Any:
    return T if typep(x, spec) else NIL


@builtin("TYPE-OF", rt=True)
def type_of(rt: Runtime, x: Any) -> Any:
    t = type(x)
    if t is int:
        if 0 <= x <= _FIXNUM[1]:
            rt.charge_cells(3)
            return lisp_list(["INTEGER", 0, _FIXNUM[1]])
        return "FIXNUM" if _FIXNUM[0] <= x else "BIGNUM"
    if t is Cons:
        return "CONS"
    if x == () and t is tuple:
        return "NULL"
    if x == "T":
        return "BOOLEAN"
    if t is str:
        return "KEYWORD" if x.startswith(":") else "SYMBOL"
    names = {Fraction: "RATIO", SingleFloat: "SINGLE-FLOAT", float: "DOUBLE-FLOAT", Character: "STANDARD-CHAR",
             HashTable: "HASH-TABLE", Gensym: "SYMBOL", Condition: "SIMPLE-ERROR"}
    if t in names:
        return names[t]
    if t is Struct:
        return x.type_name
    if t is LispString:
        rt.charge_cells(5)
        return lisp_list(["SIMPLE-ARRAY", "CHARACTER", lisp_list([len(x)])])
    if t is LispArray:
        rt.charge_cells(5)
        if len(x.dims) == 1 and x.fill is None:
            return lisp_list(["SIMPLE-VECTOR", x.dims[0]])
        return lisp_list(["SIMPLE-ARRAY", "T", lisp_list(list(x.dims))])
    if callable(x):
        return "COMPILED-FUNCTION"
    return "T"



# -- defstruct's functions (the analyzer expands defstruct into defuns that call these) -----

@builtin("%MAKE-STRUCT", standard=False)
def make_struct(type_name: str, names: Any, *values: Any) -> Struct:
    return Struct(type_name, tuple(items_of(names, "defstruct")), list(values))


def _struct(obj: Any, type_name: str, who: str) -> Struct:
    if type(obj) is Struct and obj.type_name == type_name:
        return obj
    raise LispRuntimeError(f"{who}: expected a {type_name}, found {brief_string(obj)}",
                           condition_type="TYPE-ERROR")


@builtin("%STRUCT-REF", standard=False)
def struct_ref(obj: Any, type_name: str, index: int) -> Any:
    return _struct(obj, type_name, "structure accessor").values[index]


@builtin("%STRUCT-SET", standard=False)
def struct_set(obj: Any, type_name: str, index: int, value: Any) -> Any:
    _struct(obj, type_name, "(setf structure accessor)").values[index] = value
    return value


@builtin("%STRUCT-P", standard=False)
def struct_p(obj: Any, type_name: str) -> Any:
    return T if type(obj) is Struct and obj.type_name == type_name else NIL


@builtin("%COPY-STRUCT", standard=False)
def copy_struct(obj: Any, type_name: str) -> Struct:
    s = _struct(obj, type_name, "structure copier")
    return Struct(s.type_name, s.names, list(s.values))
