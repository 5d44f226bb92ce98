"""INTERRAP's Local Planning Layer: map knowledge, routing, plan library, plan-to-POB translation.

The paper's Fig. 3 and Fig. 4 flows live in :class:`LocalPlanningLayer`;
:class:`JobRunner` runs jobs through the BBL and re-plans on surprises.
"""

from .executor import JobEvent, JobReport, JobRunner, PlanRecord
from .heading import turn_left, turn_right, turns_between
from .layer import LocalPlanningLayer, PlanOutcome, PlanProvider
from .library import LibraryEntry, LibraryReport, PlanLibrary
from .onboard import OnboardPlanner, ShopValidator, problem_text
from .pobs import POB_NAMES, PobOrder
from .provider import WorkstationPlanner, steps_of_reply
from .request import PlanRequest, build_request
from .routing import MapIndex, Route, count_shortest_paths, route
from .terms import Atom, Step, format_atom, parse_atom
from .translate import Pose, StepPobs, Translator
from .world_model import NOTHING, WorldModel

__all__ = [
    "Atom",
    "JobEvent",
    "JobReport",
    "JobRunner",
    "LibraryEntry",
    "LibraryReport",
    "LocalPlanningLayer",
    "MapIndex",
    "NOTHING",
    "OnboardPlanner",
    "POB_NAMES",
    "PlanLibrary",
    "PlanOutcome",
    "PlanProvider",
    "PlanRecord",
    "PlanRequest",
    "PobOrder",
    "Pose",
    "Route",
    "ShopValidator",
    "Step",
    "StepPobs",
    "Translator",
    "WorkstationPlanner",
    "WorldModel",
    "build_request",
    "count_shortest_paths",
    "format_atom",
    "parse_atom",
    "problem_text",
    "route",
    "steps_of_reply",
    "turn_left",
    "turn_right",
    "turns_between",
]
