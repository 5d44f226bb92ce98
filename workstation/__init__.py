"""The workstation: an asyncio CLAMR server that plans with SHOP2 for robots.

Robots send ``REQUEST PLAN``; the workstation writes a SHOP2 problem file,
runs a planner backend (our ``shop`` planner, or the real SHOP2 under SBCL),
parses its output and answers ``INFORM PLAN`` or ``INFORM FAILURE``.

The test harness (:mod:`workstation.testing`: a workstation in a thread or
a child process) is not imported with the package: its four names below
are resolved on first use, so a server never loads it.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from workstation.config import PLANNERS, WorkstationConfig
from workstation.errors import (
    BusyError,
    LimitError,
    PlannerCrashed,
    PlannerError,
    PlannerOutputError,
    PlannerTimeout,
    RequestError,
    SetupError,
    UnknownDomainError,
    WorkstationError,
)
from workstation.problem import Limits, PlanRequest, make_plan_request, render_problem, write_problem
from workstation.registry import DomainEntry, DomainRegistry, default_domains_dir
from workstation.sbcl_image import sbcl_available
from workstation.server import WorkstationServer
from workstation.shop2_output import Plan, ProblemRun, Shop2Output, Totals, parse_planner_stdout, parse_shop2_output

if TYPE_CHECKING:
    from workstation.testing import (
        RunningWorkstation,
        WorkstationProcess,
        running_workstation,
        start_workstation_process,
    )

#: The harness's names, found in workstation.testing when first asked for.
_HARNESS = frozenset({"RunningWorkstation", "WorkstationProcess", "running_workstation", "start_workstation_process"})

__all__ = [
    "PLANNERS", "WorkstationConfig", "WorkstationServer",
    "running_workstation", "RunningWorkstation", "start_workstation_process", "WorkstationProcess",
    "parse_shop2_output", "parse_planner_stdout", "Shop2Output", "ProblemRun", "Plan", "Totals",
    "make_plan_request", "render_problem", "write_problem", "PlanRequest", "Limits",
    "DomainRegistry", "DomainEntry", "default_domains_dir", "sbcl_available",
    "WorkstationError", "RequestError", "UnknownDomainError", "LimitError", "BusyError", "PlannerError",
    "PlannerCrashed", "PlannerTimeout", "PlannerOutputError", "SetupError",
]


def __getattr__(name: str) -> Any:
    if name not in _HARNESS:
        raise AttributeError(f"module 'workstation' has no attribute {name!r}")
    return getattr(import_module("workstation.testing"), name)
