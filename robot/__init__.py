"""INTERRAP robot: World Interface, Behaviour-Based, Local Planning and Cooperative Planning layers.

Subpackages: ``robot.world`` (pymunk Khepera III and warehouse), ``robot.bbl``
(POBs), ``robot.lpl`` (map knowledge, routing, plan library, plan-to-POB
translation), ``robot.cpl`` (tasks from other agents), ``robot.comms``
(CLAMR over TCP).  ``python -m robot`` runs the robot process.

This module imports nothing heavy on purpose: ``python -m robot`` applies
its memory cap before pymunk, asyncio and the planner are loaded.  The names
below are resolved on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__all__ = ["AgentConfig", "RobotAgent", "JobOutcome", "main"]

_LAZY = {
    "AgentConfig": "robot.agent",
    "RobotAgent": "robot.agent",
    "JobOutcome": "robot.agent",
    "main": "robot.cli",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'robot' has no attribute {name!r}")
    return getattr(import_module(module), name)
