"""What one job did: the plans it used, the POBs it ran, how it ended.

These records are written by the job runner (:mod:`robot.lpl.job_runner`)
and read by everything that reports on a job (the summary, the live view,
the CPL's answer to a peer), so they live apart from the runner: a reader
of a report needs none of the machinery that produced it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .pose import NodePose
from .terms import Atom, Step
from .world_model import NOTHING

__all__ = ["JobReport", "PlanRecord", "JobEvent"]


@dataclass(frozen=True)
class PlanRecord:
    """A plan the job used, and where it came from."""

    steps: tuple[Step, ...]
    source: str
    robot_cpu_s: float
    reason: str  # why this plan was needed: "task", or what forced a re-plan


@dataclass
class JobReport:
    """What a job did: the summary the robot prints at the end of it."""

    tasks: tuple[Atom, ...]
    ok: bool = False
    plans: list[PlanRecord] = field(default_factory=list)
    steps_done: list[Step] = field(default_factory=list)
    pobs: list[str] = field(default_factory=list)
    failure: str | None = None
    cancelled: bool = False  # stopped by a peer (STOP, CANCEL); ``failure`` then says who and why
    replans: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    first_pob_wall_s: float | None = None
    final_pose: NodePose | None = None
    holding: str = NOTHING
    cargo: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class JobEvent:
    """Progress for the live view: kind is plan, step, pob, pob-done, replan, note, done."""

    kind: str
    text: str
    step_index: int = -1
    step_total: int = 0
    data: Any = None
