"""The Local Planning Layer: from a task to a plan to POBs (paper, Figs. 3 and 4).

``obtain_plan`` is the paper's decision: a plan from the library when one
applies (Fig. 3, no message sent), otherwise a REQUEST PLAN to the
workstation (Fig. 4) whose answer is stored in the library; when the
workstation cannot be reached, the onboard planner if it is enabled.
``translate`` turns the plan into POBs from what the robot believes now.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from warehouse_maps import WarehouseMap

from ..errors import AuthenticationError, CommsError, NoPlanError
from .bindings import Bindings, bundled_bindings
from .library import LibraryEntry, PlanLibrary
from .onboard import OnboardPlanner
from .request import PlanRequest, build_request
from .terms import Atom, Step, format_atom
from .translate import StepPobs, Translator
from .world_model import WorldModel

__all__ = ["LocalPlanningLayer", "PlanOutcome", "PlanProvider", "PlanSource", "SOURCE_NAMES"]

PlanSource = Literal["library", "workstation", "onboard"]
#: Where a plan came from, as the summary and the progress lines say it ("4 steps from the ...").
SOURCE_NAMES: dict[str, str] = {
    "library": "plan library", "workstation": "workstation", "onboard": "onboard planner",
}


class PlanProvider(Protocol):
    """Something that answers a PlanRequest with plan steps (the workstation link)."""

    async def plan(self, request: PlanRequest) -> tuple[Step, ...]:
        """The plan; NoPlanError when the planner has none, CommsError when unreachable."""
        ...


@dataclass(frozen=True)
class PlanOutcome:
    """A plan and how the LPL got it."""

    steps: tuple[Step, ...]
    source: PlanSource
    request: PlanRequest
    entry: LibraryEntry | None
    robot_cpu_s: float  # this process's CPU while obtaining the plan (formulate, send, decode, store)
    note: str = ""


class LocalPlanningLayer:
    """Map knowledge, world model, plan library and translation for one robot."""

    def __init__(
        self,
        warehouse: WarehouseMap,
        robot_id: str,
        library: PlanLibrary | None = None,
        provider: PlanProvider | None = None,
        onboard: OnboardPlanner | None = None,
        domain: str = "forklift",
        notify: Callable[[str], None] | None = None,
        bindings: Bindings | None = None,
    ) -> None:
        """``bindings``: how the domain's operators become POBs; by default its shipped binding file."""
        self.map = warehouse
        self.robot = robot_id.upper()
        self.bindings = bindings if bindings is not None else bundled_bindings(domain)
        self.world = WorldModel.from_map(warehouse, robot_id)
        self.world.bindings = self.bindings
        self.translator = Translator(warehouse, robot_id, self.bindings)
        self.library = library if library is not None else PlanLibrary()
        self.provider = provider
        self.onboard = onboard
        self.domain = domain.upper()
        self.notify = notify or (lambda text: None)
        for report in self.library.reports:
            self.notify(report.message)

    async def obtain_plan(self, tasks: Sequence[Atom]) -> PlanOutcome:
        """A plan for ``tasks`` from the current beliefs: library, workstation, onboard."""
        cpu0 = time.process_time()
        for task in tasks:
            self.world.check_task(task)
        request = build_request(self.world, tasks, self.domain.lower())
        entry = self.library.lookup(self.domain, request.tasks, request.state)
        if entry is not None:
            return PlanOutcome(entry.steps, "library", request, entry, time.process_time() - cpu0)
        source: PlanSource = "workstation"
        note = ""
        if self.provider is None and self.onboard is None:
            raise NoPlanError(
                f"no plan for {_tasks(tasks)}: the library has none and no planner is configured"
            )
        try:
            if self.provider is None:
                raise CommsError("no workstation configured")
            steps = await self.provider.plan(request)
        except CommsError as exc:
            if self.onboard is None and isinstance(exc, AuthenticationError):   # refused, or the wrong link
                raise NoPlanError(f"no plan for {_tasks(tasks)}: the library has none and {exc}") from exc
            if self.onboard is None:
                raise NoPlanError(
                    f"no plan for {_tasks(tasks)}: the library has none and the workstation is "
                    f"unreachable ({exc}); the onboard planner is not enabled"
                ) from exc
            self.notify(f"workstation unreachable ({exc}); planning on board")
            steps = self.onboard.plan(self.domain, request.state, request.tasks)
            source, note = "onboard", str(exc)
        stored = self.library.store(self.domain, request.tasks, request.state, steps, source)
        # process_time counts this process only: with the workstation in another
        # process, the wait costs nothing and encoding/decoding is counted.
        return PlanOutcome(tuple(steps), source, request, stored, time.process_time() - cpu0, note)

    def translate(self, steps: Sequence[Step], first_index: int = 0) -> list[StepPobs]:
        """POBs for ``steps`` from the robot's believed pose and cargo."""
        return self.translator.translate_plan(steps, self.world.pose, self.world.cargo, first_index)


def _tasks(tasks: Sequence[Atom]) -> str:
    return " ".join(format_atom(t) for t in tasks)
