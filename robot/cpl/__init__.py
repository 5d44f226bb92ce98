"""INTERRAP's Cooperative Planning Layer: tasks from and to other agents over CLAMR.

Besides tasks, peers may drive the robot by hand: action requests, SEQUENCE
and CONDITIONAL (:mod:`robot.cpl.commands`), tested against its
:class:`Beliefs`, stopped by STOP and CANCEL (:class:`WorkControl`).
"""

from .beliefs import Beliefs
from .complex import ComplexLimits
from .control import WorkControl
from .execute import WorkExecutor
from .jobs import Job, JobOrigin
from .layer import MAX_QUEUED_JOBS, CooperativePlanningLayer, CplStatus

__all__ = [
    "Beliefs",
    "ComplexLimits",
    "CooperativePlanningLayer",
    "CplStatus",
    "Job",
    "JobOrigin",
    "MAX_QUEUED_JOBS",
    "WorkControl",
    "WorkExecutor",
]
