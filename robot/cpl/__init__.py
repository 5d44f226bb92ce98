"""INTERRAP's Cooperative Planning Layer: tasks from and to other agents over CLAMR."""

from .jobs import Job, JobOrigin
from .layer import MAX_QUEUED_JOBS, CooperativePlanningLayer, CplStatus

__all__ = ["CooperativePlanningLayer", "CplStatus", "Job", "JobOrigin", "MAX_QUEUED_JOBS"]
