"""The builtin functions: one module per family, one table of them all."""

from __future__ import annotations

from . import control, equality, lists, numbers, output, sequences, shop_api, strings, tables  # noqa: F401  (registration)
from .registry import BUILTINS, Builtin, instantiate

__all__ = ["BUILTINS", "Builtin", "instantiate"]
