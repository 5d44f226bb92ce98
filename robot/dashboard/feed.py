"""The robot's side of its dashboard: a JSON line of its state, ten times a wall second, down a pipe.

``python -m robot --dashboard`` starts the dashboard's web server as a child
process before the memory cap is set (:mod:`robot.dashboard.robot`), so the
server, its sockets and its pages are outside the cap.  The robot only
writes: each frame is one line of JSON (a few kilobytes) written without
blocking; when the pipe is full -- the dashboard is slow -- the frame is
dropped, so the robot never waits for a viewer.  The first line says where
the robot listens for CLAMR, so the dashboard can send it the operator's
requests like any peer.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import math
import os
from collections import deque
from typing import IO, TYPE_CHECKING, Any

from ..lpl.job import JobEvent, JobReport
from ..lpl.layer import PlanOutcome
from ..lpl.terms import format_atom
from ..lpl.translate import StepPobs
from ..lpl.world_model import NOTHING
from ..stopping import cancel_and_wait

if TYPE_CHECKING:
    from ..agent import RobotAgent

__all__ = ["StateFeed", "FRAME_S"]

#: Wall seconds between two frames.
FRAME_S = 0.1


class StateFeed:
    """Writes ``agent``'s state to ``pipe`` (the dashboard child's stdin) until closed."""

    def __init__(self, agent: RobotAgent, pipe: IO[bytes]) -> None:
        self.agent = agent
        self.fd = pipe.fileno()
        os.set_blocking(self.fd, False)
        self._pipe = pipe
        self._plan: list[str] = []
        self._step = 0
        self._steps = 0
        self._doing: str | None = None
        self._pob: str | None = None
        self._failures: deque[dict[str, Any]] = deque(maxlen=20)
        self._task: asyncio.Task[None] | None = None
        self.dropped = 0
        self._failure_ids = itertools.count(1)
        #: Every job's end seen, whoever sent it (a --task, a peer's REQUEST): the page's end-of-run count.
        self.jobs = {"done": 0, "failed": 0, "cancelled": 0}

    # --- what the job runner says ------------------------------------------------------
    def on_event(self, event: JobEvent) -> None:
        if event.kind == "plan" and isinstance(event.data, PlanOutcome):
            self._plan = [format_atom(s).lower() for s in event.data.steps]
            self._step, self._steps = 0, len(self._plan)
        elif event.kind == "step" and isinstance(event.data, StepPobs):
            self._step, self._steps, self._doing = event.step_index + 1, event.step_total, event.text.lower()
        elif event.kind == "pob":
            self._pob = event.text
        elif event.kind == "done" and isinstance(event.data, JobReport):
            report = event.data
            outcome = "cancelled" if report.cancelled else "done" if report.ok else "failed"
            self.jobs[outcome] += 1
            if not report.ok and not report.cancelled and report.failure:
                task = " ".join(format_atom(t).lower() for t in report.tasks)
                self._failures.append({"id": f"job-{next(self._failure_ids)}",
                                       "kind": "failed", "time_s": round(self.agent.world.time_s, 2),
                                       "robot": self._rid(), "task": task, "reason": report.failure,
                                       "text": f"{task} failed at {self._rid()}: {report.failure}",
                                       "diagnosis": getattr(report, "diagnosis", None)})
            self._plan, self._step, self._steps, self._doing, self._pob = [], 0, 0, None, None

    def _rid(self) -> str:
        return self.agent.config.robot_id.lower()

    # --- the frames ---------------------------------------------------------------------
    def hello(self, clamr_address: str) -> None:
        self._write({"type": "hello", "clamr": clamr_address, "robot": self._rid(), "map": self.agent.map.name})

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="dashboard-feed")

    async def close(self) -> None:
        if self._task is not None:
            await cancel_and_wait([self._task])  # the caller's own cancellation still comes through
            self._write({"type": "state", **self.state()})      # the last picture: the run as it ended
        with contextlib.suppress(OSError):
            self._pipe.close()

    async def _run(self) -> None:
        while self._write({"type": "state", **self.state()}):
            await asyncio.sleep(FRAME_S)     # the page's frame rate, not a wait for anything

    def state(self) -> dict[str, Any]:
        agent, world = self.agent, self.agent.world
        pose = world.pose()
        beliefs = agent.lpl.world
        control = agent.cpl.control
        current = control.current
        running = current.origin.message.id if current is not None and current.origin is not None else None
        rid = self._rid()
        heading = round(math.degrees(pose.heading_rad) % 360.0, 1)
        queue = [str(j.origin.message.id) if j.origin is not None and j.origin.message.id is not None
                 else " ".join(format_atom(t).lower() for t in j.tasks) for j in control.queued()]
        return {
            "time_s": round(world.time_s, 2),
            "robots": {rid: {
                "x": round(pose.x_m, 4), "y": round(pose.y_m, 4), "heading_deg": heading,
                "holding": None if beliefs.holding == NOTHING else beliefs.holding.lower(),
                "at": beliefs.pose.node, "task": str(running) if running is not None else None,
                "plan": self._plan if current is not None else [], "step": self._step, "steps": self._steps,
                "doing": self._doing if current is not None else None,
                "pob": agent.bbl.current or (self._pob if current is not None else None),
                "queue": queue, "waiting": None, "done": agent.cpl.status.jobs_done,
                "failed": agent.cpl.status.jobs_failed, "cancelled": agent.cpl.status.jobs_cancelled, "lost": False,
            }},
            "boxes": {b: {"x": round(x, 4), "y": round(y, 4), "place": None}
                      for b, (x, y) in world.box_positions().items()},
            "reserved": {},
            "messages": [r.text for r in list(agent.log.records)[-20:]],
            "failures": list(self._failures),
            "jobs": dict(self.jobs),
        }

    def _write(self, frame: dict[str, Any]) -> bool:
        """One line down the pipe; False once the dashboard has gone (the feed then stops)."""
        line = json.dumps(frame, separators=(",", ":")).encode("utf-8") + b"\n"
        try:
            written = os.write(self.fd, line)
        except BlockingIOError:
            self.dropped += 1          # the dashboard is behind: this frame is not worth waiting for
            return True
        except OSError:
            return False
        if written < len(line):        # a partial line: finish it, the reader must never see half a frame
            try:
                os.set_blocking(self.fd, True)
                os.write(self.fd, line[written:])
            except OSError:
                return False
            finally:
                os.set_blocking(self.fd, False)
        return True
