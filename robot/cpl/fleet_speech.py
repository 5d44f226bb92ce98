"""The fleet's CLAMR vocabulary: the speech acts the coordinator and the robots exchange.

Every message here is an ordinary CLAMR speech act (docs/clamr.md); this
module only spells the fleet's actions and parameters once, for both sides:

==================  ==========================================================
``ANNOUNCE``        INFORM, coordinator to idle robots: a round of tasks to bid on
``TASK``            OFFER, robot to coordinator: its cost for one announced task;
                    answered by ACK-LEDGE (won) or INFORM ``AWARD`` (lost)
``RESERVE``         REQUEST, robot to coordinator: a whole route; ACK-LEDGE, then
                    INFORM ``RESERVE`` when granted (``WAITING`` first if not yet)
``WAITING``         INFORM, coordinator to robot: who holds what it needs
``RELEASE``         INFORM, robot to coordinator: nodes and tracks driven past
``STATUS``          INFORM, robot to coordinator: its lease and its state
==================  ==========================================================

Readers raise :class:`~robot.errors.FleetError` with what was expected and
found; nothing received is evaluated.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from clamr import Message, Performative, Symbol, Value, acknowledge, from_plain, to_plain

from ..errors import FleetError

__all__ = [
    "track_key",
    "COORDINATOR",
    "announce",
    "read_announce",
    "offer",
    "read_offer",
    "award_notice",
    "reserve",
    "read_reserve",
    "waiting",
    "read_waiting",
    "granted",
    "release",
    "read_release",
    "status",
    "read_status",
    "accept",
]

#: The coordinator's name as sender and receiver.
COORDINATOR = "coordinator"


def _sym(value: Value | None, what: str) -> str:
    if not isinstance(value, Symbol):
        raise FleetError(f"expected {what} as a symbol, found {value!r:.60}")
    return value.name.lower()


def _syms(value: Value | None, what: str) -> list[str]:
    if value is None or (isinstance(value, Symbol) and value.upper == "NIL"):
        return []
    if not isinstance(value, tuple):
        raise FleetError(f"expected {what} as a list of symbols, found {value!r:.60}")
    return [_sym(v, what) for v in value]


def _pairs(value: Value | None, what: str) -> list[tuple[str, str]]:
    out = []
    for item in value if isinstance(value, tuple) else ():
        names = _syms(item, what)
        if len(names) != 2:
            raise FleetError(f"expected {what} as pairs of nodes, found {item!r:.60}")
        out.append((names[0], names[1]))
    if value is not None and not isinstance(value, tuple) and not (isinstance(value, Symbol) and value.upper == "NIL"):
        raise FleetError(f"expected {what} as a list of node pairs, found {value!r:.60}")
    return out


def _items(value: Value | None, what: str) -> tuple[Value, ...]:
    if value is None or (isinstance(value, Symbol) and value.upper == "NIL"):
        return ()
    if not isinstance(value, tuple):
        raise FleetError(f"expected {what} as a list, found {value!r:.60}")
    return value


def _number(value: Value | None, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FleetError(f"expected {what} as a number, found {value!r:.60}")
    return float(value)


def _inform(action: str, params: Mapping[str, Any], **envelope: Any) -> Message:
    return Message(Performative.INFORM, action=action, params={k: from_plain(v) for k, v in params.items()},
                   **envelope)


# --- contract net ------------------------------------------------------------------
def announce(round_number: int, deadline_s: float, tasks: Sequence[tuple[str, str, str, str]], *,
             id: str, receiver: str) -> Message:
    """``(:round N :deadline-s T :tasks ((task-id box from to) ...))``."""
    return _inform("ANNOUNCE", {"round": round_number, "deadline-s": round(deadline_s, 3), "tasks": list(tasks)},
                   sender=COORDINATOR, receiver=receiver, id=id)


def read_announce(message: Message) -> tuple[int, float, list[tuple[str, str, str, str]]]:
    tasks = []
    for item in _items(message.param("tasks"), ":tasks"):
        names = _syms(item, "an announced task")
        if len(names) != 4:
            raise FleetError(f"expected (task-id box from to), found {item!r:.60}")
        tasks.append((names[0], names[1], names[2], names[3]))
    return int(_number(message.param("round"), ":round")), _number(message.param("deadline-s"), ":deadline-s"), tasks


def offer(task_id: str, task: Sequence[str], cost: float, *, id: str, sender: str) -> Message:
    return Message(Performative.OFFER, action="TASK",
                   params={"task": from_plain(tuple(p.lower() for p in task)), "task-id": Symbol(task_id),
                           "cost": round(cost, 3)},
                   sender=sender, receiver=COORDINATOR, id=id, conversation_id=task_id)


def read_offer(message: Message) -> tuple[str, float]:
    """(task id, cost) of an OFFER."""
    return _sym(message.param("task-id"), ":task-id"), _number(message.param("cost"), ":cost")


def award_notice(to: Message, task_id: str, winner: str, cost: float) -> Message:
    """The answer to an offer that lost: who won, for what."""
    return _inform("AWARD", {"task-id": task_id, "winner": winner, "cost": round(cost, 3)},
                   sender=COORDINATOR, receiver=to.sender, in_reply_to=to.id, conversation_id=to.conversation_id)


def accept(to: Message, id: str) -> Message:
    """The answer to the offer that won (the task itself follows as a REQUEST)."""
    return acknowledge(to, id=id, sender=COORDINATOR)


# --- reservations ------------------------------------------------------------------
def reserve(task_id: str, nodes: Iterable[str], tracks: Iterable[tuple[str, str]], *, id: str,
            sender: str) -> Message:
    return Message(Performative.REQUEST, action="RESERVE",
                   params={"task": Symbol(task_id), "nodes": from_plain(list(nodes)),
                           "tracks": from_plain([list(t) for t in tracks])},
                   sender=sender, receiver=COORDINATOR, id=id)


def read_reserve(message: Message) -> tuple[str, list[str], list[tuple[str, str]]]:
    return (_sym(message.param("task"), ":task"), _syms(message.param("nodes"), ":nodes"),
            _pairs(message.param("tracks"), ":tracks"))


def waiting(task_id: str, blocked_by: Sequence[str], on: Sequence[str], *, receiver: str) -> Message:
    """``on`` holds nodes and track names (``a~b``); a track goes on the wire as the pair ``(a b)``."""
    disputed = [r.split("~") if "~" in r else r for r in on]
    return _inform("WAITING", {"task": task_id, "blocked-by": list(blocked_by), "on": disputed},
                   sender=COORDINATOR, receiver=receiver)


def read_waiting(message: Message) -> tuple[list[str], list[str]]:
    """(robots, resources) a WAITING notice names; resources are nodes or ``a~b`` track names."""
    on: list[str] = []
    for value in _items(message.param("on"), ":on"):
        on.append("~".join(_syms(value, ":on")) if isinstance(value, tuple) else _sym(value, ":on"))
    return _syms(message.param("blocked-by"), ":blocked-by"), on


def granted(to: Message, id: str) -> Message:
    return _inform("RESERVE", {"granted": Symbol("t")}, sender=COORDINATOR, receiver=to.sender, id=id,
                   in_reply_to=to.id)


def release(nodes: Iterable[str], tracks: Iterable[tuple[str, str]], at: str, *, sender: str,
            everything: bool = False) -> Message:
    params: dict[str, Any] = {"nodes": list(nodes), "tracks": [list(t) for t in tracks], "at": at}
    if everything:
        params["all"] = Symbol("t")
    return _inform("RELEASE", params, sender=sender, receiver=COORDINATOR)


def read_release(message: Message) -> tuple[list[str], list[tuple[str, str]], str, bool]:
    every = message.param("all")
    return (_syms(message.param("nodes"), ":nodes"), _pairs(message.param("tracks"), ":tracks"),
            _sym(message.param("at"), ":at"), isinstance(every, Symbol) and every.upper == "T")


# --- status ------------------------------------------------------------------------
def status(fields: Mapping[str, Any], *, sender: str) -> Message:
    """A robot's STATUS: plain values (None becomes nil)."""
    return _inform("STATUS", {k: (Symbol("nil") if v is None else v) for k, v in fields.items()},
                   sender=sender, receiver=COORDINATOR)


def read_status(message: Message) -> dict[str, Any]:
    """The STATUS fields as plain values (symbols lower case, nil as None); needs ``:time-s``."""
    out: dict[str, Any] = {}
    for key, value in message.params.items():
        plain: Any = to_plain(value)
        if isinstance(plain, str):
            plain = None if plain.upper() == "NIL" else plain.lower()
        elif isinstance(plain, tuple):      # a list of names, or of steps (the plan): "(!move robot1 n00 n01)"
            plain = [f"({' '.join(str(q).lower() for q in p)})" if isinstance(p, tuple) else str(p).lower()
                     for p in plain]
        out[key] = plain
    out["time-s"] = _number(message.param("time-s"), ":time-s")
    return out


def track_key(a: str, b: str) -> str:
    """The one name of the track between nodes ``a`` and ``b``, whichever way it is driven: ``n20~n21``."""
    return f"{a}~{b}" if a <= b else f"{b}~{a}"
