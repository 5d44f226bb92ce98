"""The table of builtin functions and how a run instantiates them.

A builtin is a Python function registered under one or more Lisp names.
Those that need the run (to count allocations, call a function a symbol
names, write the trace) take the :class:`~shop.lisp.runtime.Runtime` as
their first argument and are bound to it when a run starts.  A builtin with
several values (``floor``, ``gethash``) has a second function returning all
of them as a tuple; the plain one returns the primary value, so a caller
that wants only that pays nothing for the rest.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ...errors import ShopUsageError
from ..runtime import Runtime

__all__ = ["Builtin", "BUILTINS", "builtin", "instantiate", "lisp_name"]


@dataclass(frozen=True)
class Builtin:
    name: str
    fn: Callable[..., Any]
    needs_rt: bool = False
    mv: Callable[..., Any] | None = None
    standard: bool = True
    """A COMMON-LISP function: a program cannot redefine it (SBCL's package lock)."""


BUILTINS: dict[str, Builtin] = {}


def lisp_name(fn: Any, name: str) -> Any:
    """Give FN the name the printer shows (``#<FUNCTION NAME>``)."""
    try:
        fn.lisp_name = name
    except (AttributeError, TypeError):
        pass
    return fn


def builtin(*names: str, rt: bool = False, mv: Callable[..., Any] | None = None,
            standard: bool = True) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register the decorated function under NAMES (upper case Lisp names)."""

    def register(fn: Callable[..., Any]) -> Callable[..., Any]:
        for name in names:
            if name in BUILTINS:
                raise ShopUsageError(f"builtin {name} registered twice")
            BUILTINS[name] = Builtin(name, fn, rt, mv, standard)
        lisp_name(fn, names[0])
        return fn

    return register


def instantiate(b: Builtin, runtime: Runtime, multiple: bool = False) -> Callable[..., Any]:
    """The callable a run uses for B (its all-values variant with MULTIPLE)."""
    fn = b.mv if multiple else b.fn
    assert fn is not None
    if not b.needs_rt:
        return fn
    bound = functools.partial(fn, runtime)
    return lisp_name(bound, b.name)  # type: ignore[no-any-return]
