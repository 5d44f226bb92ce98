"""Python functions standing in for Lisp ones, registered per domain.

There is no process-wide table: a function registered for one domain is
seen by that domain's ``call``/``eval``/``assign`` forms only, so two
domains (or two workstation requests) never see each other's overrides.
:func:`register_function` registers one function in several domains at
once; :meth:`shop.Domain.register_function` in one;
:meth:`shop.lisp.LispProgram.register_function` in one Lisp program.
"""

from __future__ import annotations

from collections.abc import Callable

from .errors import ShopUsageError
from .model import Domain
from .terms import Term

__all__ = ["register_function"]


def register_function(name: str, fn: Callable[..., Term], *domains: Domain) -> None:
    """Let ``call``/``eval`` in each of DOMAINS use FN under NAME (case-insensitive; terms in, a term out).

    It wins over a ``defun`` of the same name in the domain's Lisp files.
    """
    if not domains:
        raise ShopUsageError(f"register_function: expected the domains to register {name.upper()} in, found none "
                             "(there is no process-wide registry: pass each domain, or use "
                             "Domain.register_function)")
    for domain in domains:
        domain.register_function(name, fn)
