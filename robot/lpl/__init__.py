"""INTERRAP's Local Planning Layer: map knowledge, routing, plan library, plan-to-POB translation.

The paper's Fig. 3 and Fig. 4 flows live in :class:`LocalPlanningLayer`;
:class:`JobRunner` runs jobs through the BBL and re-plans on surprises,
asking the domain's :class:`DomainPolicy` what a failure means.
"""

from .binding_policy import BindingPolicy
from .bindings import Bindings, bundled_bindings, load_bindings, read_bindings
from .domains import policy_for
from .forklift_policy import ForkliftPolicy
from .heading import turn_left, turn_right, turns_between
from .job import JobEvent, JobReport, PlanRecord
from .job_runner import JobRunner
from .layer import LocalPlanningLayer, PlanOutcome, PlanProvider
from .library import LibraryEntry, LibraryReport, PlanLibrary
from .onboard import OnboardPlanner, ShopValidator, problem_text
from .pobs import POB_NAMES, PobOrder
from .policy import DomainPolicy, RecoveryActions
from .pose import NodePose
from .provider import WorkstationPlanner, steps_of_reply
from .request import PlanRequest, build_request
from .routing import MapIndex, Route, count_shortest_paths, route
from .stop import StopRequest
from .terms import Atom, Step, format_atom, parse_atom
from .translate import StepPobs, Translator
from .world_model import NOTHING, WorldModel

__all__ = [
    "Atom",
    "BindingPolicy",
    "Bindings",
    "DomainPolicy",
    "ForkliftPolicy",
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
    "RecoveryActions",
    "NodePose",
    "Route",
    "ShopValidator",
    "Step",
    "StepPobs",
    "StopRequest",
    "Translator",
    "WorkstationPlanner",
    "WorldModel",
    "build_request",
    "bundled_bindings",
    "load_bindings",
    "read_bindings",
    "count_shortest_paths",
    "format_atom",
    "parse_atom",
    "policy_for",
    "problem_text",
    "route",
    "steps_of_reply",
    "turn_left",
    "turn_right",
    "turns_between",
]
