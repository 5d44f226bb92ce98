"""A planner for the SHOP2 language that finds SHOP2's plans, in Python (its core optionally compiled by mypyc).

Read real SHOP2 domain and problem files (:func:`read_domain`,
:func:`read_problems`, :func:`read_file`), plan (:func:`find_plans`), check a
plan (:func:`validate_plan`) and print it as SHOP2 does
(:func:`format_plans_lisp`).  The Lisp reader is public too: :func:`parse_sexpr`
reads one s-expression, :func:`read_form` one form at an offset of a larger
text (SHOP2's printout, a log), returning where it ends.
"""

from __future__ import annotations

from pathlib import Path

# First: importing shop.native decides, before any core module is imported, whether the compiled
# build or the source is loaded (see shop/native.py).
from . import native  # noqa: F401
from .errors import (
    PlanningError,
    PlanValidationError,
    ShopDomainError,
    ShopError,
    ShopEvalError,
    ShopSyntaxError,
    ShopUsageError,
)
from .loader import Library, read_domain, read_file, read_library, read_problems
from .model import Axiom, Domain, Method, Operator, Problem
from .overrides import register_function
from .plan import Plan, PlanResult, PlanStats, TreeNode
from .planner import find_plans
from .printer import format_plan_steps, format_plans_lisp, format_step
from .reader import parse_sexpr, read_form
from .terms import Dotted, LispString, SingleFloat, format_term
from .validate import validate_plan

__all__ = [
    "Axiom", "Domain", "Dotted", "Library", "LispString", "Method", "Operator", "Plan",
    "PlanResult", "PlanStats", "PlanValidationError", "PlanningError", "Problem",
    "ShopDomainError", "ShopError", "ShopEvalError", "ShopSyntaxError", "ShopUsageError", "SingleFloat",
    "TreeNode", "domain_path", "find_plans", "format_plan_steps", "format_plans_lisp",
    "format_step", "format_term", "parse_sexpr", "read_domain", "read_file", "read_form", "read_library",
    "read_problems", "register_function", "validate_plan",
]

_DOMAINS_DIR = Path(__file__).resolve().parent / "domains"


def domain_path(name: str) -> Path:
    """Path of a domain file shipped with the package (``forklift``, ``forklift-example``)."""
    path = _DOMAINS_DIR / f"{name}.lisp"
    if not path.is_file():
        raise ShopError(f"no shipped domain file {name}.lisp in {_DOMAINS_DIR}")
    return path
