"""The coordinator's state as plain data, for the views and the dashboard (through the runner's hub)."""

from __future__ import annotations

from typing import Any

from ..lpl.terms import format_atom
from .state import FleetState

__all__ = ["fleet_state_snapshot"]


def fleet_state_snapshot(state: FleetState) -> dict[str, Any]:
    """Tasks (a queued one with its place in its robot's queue), failures, reservations, each robot's figures."""
    places = {tid: i for r in state.robots.values() for i, tid in enumerate(r.queued, start=1)}
    return {
        "time_s": state.clock_s,
        "tasks": {t.id: {"box": t.box, "from": t.source, "to": t.target, "state": t.state, "robot": t.robot,
                         "given": [format_atom(a).lower() for a in t.given],
                         **({"place": places[t.id]} if t.id in places else {})}
                  for t in state.dispatcher.tasks.values()},
        "failures": list(state.failures),
        "reservations": state.table.snapshot(),
        "wanted": state.table.wanted(),
        "robots": {r.id: {"status": dict(r.status), "lost_at_s": r.lost_at_s, "tasks_done": r.tasks_done,
                          "waits": r.waits, "wait_s": round(r.wait_s, 2), "task": r.current,
                          "queued": list(r.queued), "lost_note": r.lost_note}
                   for r in state.robots.values()},
    }
