"""Helpers the builtins share: keyword arguments, :test and :key, sequences."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ...terms import LispString
from ..errors import LispRuntimeError
from ..printer import brief_string
from ..runtime import Runtime
from ..values import NIL, Cons, LispArray, lisp_list, list_items
from .equality import eq, eql, equal, equalp

__all__ = ["keywords", "test_of", "key_of", "items_of", "rebuild", "truthy", "type_error", "seq_kind",
           "index_arg"]

_FAST_TESTS: dict[int, Callable[[Any, Any], bool]] = {}


def type_error(who: str, what: str, x: Any) -> LispRuntimeError:
    return LispRuntimeError(f"{who}: expected {what}, found {brief_string(x)}", condition_type="TYPE-ERROR")


def truthy(x: Any) -> bool:
    return not (x == () and type(x) is tuple)


def keywords(args: tuple[Any, ...], allowed: tuple[str, ...], who: str) -> dict[str, Any]:
    """The keyword arguments ARGS (alternating :KEY value) as a dict."""
    if len(args) % 2:
        raise LispRuntimeError(f"{who}: odd number of keyword arguments")
    out: dict[str, Any] = {}
    allow_other = False
    for i in range(0, len(args), 2):
        k = args[i]
        if k == ":ALLOW-OTHER-KEYS":
            allow_other = truthy(args[i + 1])
            continue
        if type(k) is not str or k not in allowed:
            if k in out or allow_other:
                continue
            raise LispRuntimeError(f"{who}: unknown keyword argument {brief_string(k)}; expected one of "
                                   + " ".join(allowed))
        out.setdefault(k, args[i + 1])  # the leftmost occurrence wins
    return out


def _builtin_test(f: Any) -> Callable[[Any, Any], bool] | None:
    name = getattr(f, "lisp_name", None)
    return {"EQ": eq, "EQL": eql, "EQUAL": equal, "EQUALP": equalp}.get(name) if isinstance(name, str) else None


def test_of(rt: Runtime, opts: dict[str, Any], who: str) -> Callable[[Any, Any], bool]:
    """The two-argument predicate of :test / :test-not (default eql)."""
    if ":TEST" in opts:
        f = rt.function(opts[":TEST"], who)
        fast = _builtin_test(f)
        if fast is not None:
            return fast
        return lambda a, b: truthy(f(a, b))
    if ":TEST-NOT" in opts:
        g = rt.function(opts[":TEST-NOT"], who)
        return lambda a, b: not truthy(g(a, b))
    return eql


def key_of(rt: Runtime, opts: dict[str, Any], who: str) -> Callable[[Any], Any] | None:
    k = opts.get(":KEY", NIL)
    if k == () and type(k) is tuple:
        return None
    f = rt.function(k, who)
    if getattr(f, "lisp_name", None) == "IDENTITY":
        return None
    return f


def seq_kind(x: Any, who: str) -> str:
    t = type(x)
    if t is Cons or (t is tuple and x == ()):
        return "list"
    if t is LispArray and len(x.dims) == 1:
        return "vector"
    if t is LispString:
        return "string"
    raise type_error(who, "a sequence", x)


def items_of(x: Any, who: str) -> list[Any]:
    """The elements of a sequence (list, vector, string) as a Python list."""
    t = type(x)
    if t is Cons:
        return list_items(x, who)
    if t is tuple and x == ():
        return []
    if t is LispArray and len(x.dims) == 1:
        return list(x.active())
    if t is LispString:
        from ..values import Character

        return [Character(c) for c in x]
    raise type_error(who, "a sequence", x)


def rebuild(rt: Runtime, kind: str, items: list[Any], who: str) -> Any:
    """A new sequence of KIND ("list", "vector", "string") holding ITEMS."""
    if kind == "list":
        rt.charge_cells(len(items))
        return lisp_list(items)
    if kind == "vector":
        rt.fuel.charge(8 * len(items), who)
        return LispArray(items, (len(items),))
    from ..values import Character

    chars = []
    for c in items:
        if type(c) is not Character:
            raise type_error(who, "a character (the sequence is a string)", c)
        chars.append(c.char)
    rt.fuel.charge(len(chars), who)
    return LispString("".join(chars))


def index_arg(x: Any, who: str) -> int:
    if type(x) is not int or x < 0:
        raise type_error(who, "a non-negative integer index", x)
    return x
