"""INTERRAP's layers assembled once, for the single robot and the fleet member alike.

Both agents stack the same layers over a :class:`~robot.world.interface.RobotInterface`
(the pymunk world in the process, or the fleet's world over a link): the
BBL on the interface, the LPL on the map with its plan library and
planners, the job runner between them, and the CPL on the LPL's beliefs,
its world changes bumping the runner's world version.  What differs
between them is said in :class:`LayerOptions` and applied here, while the
layers are put together, so no agent reaches into a layer afterwards.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path

from warehouse_maps import WarehouseMap

from .bbl import BehaviourLayer
from .cpl import CooperativePlanningLayer
from .lpl.bindings import load_bindings
from .lpl.job import JobEvent
from .lpl.job_runner import JobRunner
from .lpl.layer import LocalPlanningLayer, PlanOutcome, PlanProvider
from .lpl.library import PlanLibrary
from .lpl.onboard import OnboardPlanner
from .world.interface import RobotInterface

__all__ = ["LayerOptions", "Layers", "build_layers"]


def _quiet(text: str) -> None:
    """The default ``notify``: say nothing."""


@dataclass(frozen=True)
class LayerOptions:
    """What one robot's layers are made of, beyond its interface, map and planners."""

    robot_id: str
    domain: str = "forklift"
    #: The domain's binding file (which operator becomes which POBs); None: the one shipped for ``domain``.
    bindings_path: Path | None = None
    notify: Callable[[str], None] = _quiet
    on_event: Callable[[JobEvent], None] | None = None
    realtime_factor: float | None = None
    #: Control periods between two yields to the loop; None: the job runner's own.
    ticks_per_yield: int | None = None
    #: False: the robot believes no box is anywhere until told (a fleet's boxes come off the truck, not the map).
    cargo_from_map: bool = True
    #: Tracks no route of this robot may use (a fleet member keeps off the other robots' homes).
    avoid: frozenset[frozenset[str]] = frozenset()
    #: Awaited with each plan before it runs (a fleet member reserves the plan's route first).
    before_plan: Callable[[PlanOutcome], Awaitable[None]] | None = None


@dataclass(frozen=True)
class Layers:
    """One robot's layers, bottom up."""

    bbl: BehaviourLayer
    lpl: LocalPlanningLayer
    runner: JobRunner
    cpl: CooperativePlanningLayer


def build_layers(
    warehouse: WarehouseMap,
    interface: RobotInterface,
    library: PlanLibrary,
    provider: PlanProvider | None,
    onboard: OnboardPlanner | None,
    options: LayerOptions,
) -> Layers:
    """The layers over ``interface``, planning with ``provider`` (and ``onboard`` when it has no plan)."""
    bindings = load_bindings(options.bindings_path, options.domain) if options.bindings_path else None
    bbl = BehaviourLayer(interface)
    lpl = LocalPlanningLayer(warehouse, options.robot_id, library, provider, onboard, options.domain,
                             options.notify, bindings=bindings)
    if not options.cargo_from_map:
        lpl.world.cargo.clear()
    lpl.translator.blocked |= options.avoid
    runner = JobRunner(lpl, bbl, options.on_event, options.realtime_factor)
    if options.ticks_per_yield is not None:
        runner.ticks_per_yield = options.ticks_per_yield
    runner.before_plan = options.before_plan

    def world_changed() -> None:
        runner.world_version += 1       # a peer changed the beliefs: a running plan is checked again

    cpl = CooperativePlanningLayer(options.robot_id, lpl.world, world_changed, options.notify, options.domain,
                                   sensors=interface)
    return Layers(bbl, lpl, runner, cpl)
