"""Constructors for the common messages of the robot/workstation exchange.

They take plain Python data (``str`` names, tuples of ``str`` for facts and
plan steps) and build validated messages.  A reply constructor takes the
message it answers (or just its id) as ``to``: with a message, the reply's
``in_reply_to``, ``receiver``, ``sender`` and ``conversation_id`` are
filled in from it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Final, TypedDict

from .errors import ValidationError
from .model import AnyMessage, Conditional, Id, IdLike, Message, Performative, Sequence, SymbolLike
from .symbols import Symbol
from .values import Params, PlainValue, Value, check_value, from_plain, normalize_key, to_plain

__all__ = [
    "request",
    "request_plan",
    "inform_plan",
    "acknowledge",
    "inform_failure",
    "inform_status",
    "query_status",
    "offer_task",
    "signal",
    "request_when",
    "plan_steps",
    "plan_of",
    "PLAN",
    "STATUS",
    "SIGNAL",
    "TASK",
]

PLAN: Final = Symbol("PLAN")
STATUS: Final = Symbol("STATUS")
SIGNAL: Final = Symbol("SIGNAL")
TASK: Final = Symbol("TASK")

#: Anything :func:`from_plain` accepts: names as ``str``, numbers, tuples or lists of them, or built values.
Plain = object
Who = SymbolLike


class _Envelope(TypedDict):
    in_reply_to: IdLike
    sender: SymbolLike
    receiver: SymbolLike
    conversation_id: IdLike


def _reply_envelope(to: AnyMessage | IdLike, sender: Who, receiver: Who, conversation_id: IdLike) -> _Envelope:
    if isinstance(to, (Message, Sequence, Conditional)):
        if to.id is None:
            raise ValidationError("expected the message being answered to have an :id, found none")
        return {
            "in_reply_to": to.id,
            "sender": sender if sender is not None else to.receiver,
            "receiver": receiver if receiver is not None else to.sender,
            "conversation_id": conversation_id if conversation_id is not None else to.conversation_id,
        }
    return {"in_reply_to": to, "sender": sender, "receiver": receiver, "conversation_id": conversation_id}


def _built_params(values: dict[str, object]) -> Params:
    """Params from values that are already valid (made by from_plain or checked), without a second walk."""
    items: list[tuple[str, Value]] = [(normalize_key(k), v) for k, v in values.items()]  # type: ignore[misc]
    index = dict(items)
    if len(index) != len(items):
        return Params(values)  # let the full constructor report the duplicate
    return Params._trusted(items, index)


def request(
    action: str | Symbol,
    params: Mapping[str, Plain] | None = None,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    reply_by: float | None = None,
) -> Message:
    """A generic ``REQUEST``; ``params`` values are given in plain form (see :func:`from_plain`).

    Request constructors leave ``id`` optional because messages inside a
    SEQUENCE need none and :class:`clamr.aio.ClamrClient` fills it in; a
    top-level request without one is refused by ``Connection.send``.

    >>> encode_text(request("FOLLOW_LINE", id="ws-1"))
    '(REQUEST :id ws-1 :action FOLLOW_LINE)'
    """
    return Message(
        Performative.REQUEST,
        action=action,
        params={k: from_plain(v) for k, v in (params or {}).items()},
        id=id,
        sender=sender,
        receiver=receiver,
        conversation_id=conversation_id,
        reply_by=reply_by,
    )


def request_plan(
    *,
    domain: str | Symbol,
    problem: str | Symbol,
    state: Iterable[Plain],
    tasks: Iterable[Plain],
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    reply_by: float | None = None,
    **extra_params: Plain,
) -> Message:
    """``REQUEST :action PLAN :params (:domain :problem :state :tasks)``.

    ``state`` is an iterable of facts and ``tasks`` of task atoms, each a
    tuple of names (``('at', 'robot1', 'node1')``).  Extra keyword arguments
    become extra parameters after ``:tasks``.

    >>> m = request_plan(domain="forklift", problem="example", state=[("at", "robot1", "node1")],
    ...                  tasks=[("unload", "robot1", "block1", "node11")], id="r1-7")
    >>> print(encode_text(m))  # doctest: +NORMALIZE_WHITESPACE
    (REQUEST :id r1-7 :action PLAN :params (:domain forklift :problem example
     :state ((at robot1 node1)) :tasks ((unload robot1 block1 node11))))
    """
    params: dict[str, object] = {
        "domain": from_plain(domain),
        "problem": from_plain(problem),
        "state": tuple(from_plain(f) for f in state),
        "tasks": tuple(from_plain(t) for t in tasks),
    }
    for key, value in extra_params.items():
        params[key.replace("_", "-")] = from_plain(value)
    return Message(
        Performative.REQUEST,
        action=PLAN,
        params=_built_params(params),
        id=id,
        sender=sender,
        receiver=receiver,
        conversation_id=conversation_id,
        reply_by=reply_by,
    )


def inform_plan(
    to: AnyMessage | Id | str,
    plan: Iterable[Plain] | None,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    **extra_params: Plain,
) -> Message:
    """``INFORM :action PLAN :params (:steps N :plan (...))`` answering ``to``.

    ``plan`` is an iterable of steps such as ``('!MOVE', 'ROBOT1', 'NODE1',
    'NODE6')``; ``None`` means "no plan" (``:steps 0 :plan nil``; a
    ``:reason`` may be given as a keyword argument).  An empty plan (the
    goal already holds) is ``:steps 0 :plan ()``.

    >>> encode_text(inform_plan("r1-7", [("!pickup", "robot1", "block1")], id="ws-32"))
    '(INFORM :id ws-32 :in-reply-to r1-7 :action PLAN :params (:steps 1 :plan ((!pickup robot1 block1))))'
    """
    params: dict[str, object]
    if plan is None:
        params = {"steps": 0, "plan": Symbol("nil")}
    else:
        steps = tuple(from_plain(s) for s in plan)
        params = {"steps": len(steps), "plan": steps}
    for key, value in extra_params.items():
        if isinstance(value, str) and key == "reason":
            check_value(value)
            params["reason"] = value
        else:
            params[key.replace("_", "-")] = from_plain(value)
    return Message(
        Performative.INFORM,
        action=PLAN,
        params=_built_params(params),
        id=id,
        **_reply_envelope(to, sender, receiver, conversation_id),
    )


def acknowledge(
    to: AnyMessage | Id | str,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
) -> Message:
    """``ACK-LEDGE :in-reply-to ...``: "I have your request and am working on it".

    >>> encode_text(acknowledge("r1-7", id="ws-31", sender="workstation", receiver="robot1"))
    '(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)'
    """
    return Message(Performative.ACK_LEDGE, id=id, **_reply_envelope(to, sender, receiver, conversation_id))


def inform_failure(
    to: AnyMessage | Id | str | None,
    *,
    reason: str,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    **extra_params: Plain,
) -> Message:
    """``INFORM :action FAILURE :params (:reason "...")``: a failure a person can read.

    ``to=None`` makes an unsolicited failure (e.g. answering a line that
    could not be decoded, whose id is unknown).  CR/LF in ``reason`` are
    replaced by spaces.

    >>> encode_text(inform_failure("r1-7", reason="no plan for (unload robot1 block9 node11)", id="ws-33"))
    '(INFORM :id ws-33 :in-reply-to r1-7 :action FAILURE :params (:reason "no plan for (unload robot1 block9 node11)"))'
    """
    text = reason.replace("\r\n", " ").replace("\n", " ").replace("\r", " ")
    params: dict[str, object] = {"reason": text}
    for key, value in extra_params.items():
        params[key.replace("_", "-")] = from_plain(value)
    env = _reply_envelope(to, sender, receiver, conversation_id)
    return Message(Performative.INFORM, action="FAILURE", params=params, id=id, **env)


def query_status(
    *,
    id: Id | str | None = None,
    about: Plain | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
) -> Message:
    """``QUERY :action STATUS`` (optionally ``:params (:about X)``), answered by an INFORM STATUS.

    >>> encode_text(query_status(id="ws-40", sender="workstation", receiver="robot1"))
    '(QUERY :sender workstation :receiver robot1 :id ws-40 :action STATUS)'
    """
    params = {"about": from_plain(about)} if about is not None else {}
    return Message(
        Performative.QUERY, action=STATUS, params=params, id=id, sender=sender, receiver=receiver,
        conversation_id=conversation_id,
    )


def inform_status(
    to: AnyMessage | Id | str,
    status: Mapping[str, Plain],
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
) -> Message:
    """``INFORM :action STATUS :params (...)`` answering a status query.

    >>> encode_text(inform_status("ws-40", {"at": "node6", "holding": "block1"}, id="r1-9"))
    '(INFORM :id r1-9 :in-reply-to ws-40 :action STATUS :params (:at node6 :holding block1))'
    """
    return Message(
        Performative.INFORM,
        action=STATUS,
        params={k: from_plain(v) for k, v in status.items()},
        id=id,
        **_reply_envelope(to, sender, receiver, conversation_id),
    )


def offer_task(
    task: Plain,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    reply_by: float | None = None,
) -> Message:
    """``OFFER :action TASK :params (:task (...))``: accepted by ACK-LEDGE, declined by INFORM FAILURE.

    >>> encode_text(offer_task(("unload", "robot1", "block1", "node11"), id="r1-8"))
    '(OFFER :id r1-8 :action TASK :params (:task (unload robot1 block1 node11)))'
    """
    return Message(
        Performative.OFFER, action=TASK, params={"task": from_plain(task)}, id=id, sender=sender,
        receiver=receiver, conversation_id=conversation_id, reply_by=reply_by,
    )


def signal(
    name: str | Symbol,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    **extra_params: Plain,
) -> Message:
    """``INFORM :action SIGNAL :params (:name NAME)``: fires a pending REQUEST-QUEST-WHEN.

    >>> encode_text(signal("block-arrived", sender="ramp1"))
    '(INFORM :sender ramp1 :action SIGNAL :params (:name block-arrived))'
    """
    params: dict[str, object] = {"name": from_plain(name)}
    for key, value in extra_params.items():
        params[key.replace("_", "-")] = from_plain(value)
    return Message(
        Performative.INFORM, action=SIGNAL, params=params, id=id, sender=sender, receiver=receiver,
        conversation_id=conversation_id,
    )


def request_when(
    signal_name: str | Symbol,
    action: str | Symbol,
    params: Mapping[str, Plain] | None = None,
    *,
    id: Id | str | None = None,
    sender: Who = None,
    receiver: Who = None,
    conversation_id: Id | str | None = None,
    reply_by: float | None = None,
) -> Message:
    """``REQUEST-QUEST-WHEN :signal S :action A``: do the action when signal ``S`` arrives.

    >>> encode_text(request_when("block-arrived", "PICKUP", id="ws-5"))
    '(REQUEST-QUEST-WHEN :id ws-5 :signal block-arrived :action PICKUP)'
    """
    return Message(
        Performative.REQUEST_QUEST_WHEN,
        signal=signal_name,
        action=action,
        params={k: from_plain(v) for k, v in (params or {}).items()},
        id=id,
        sender=sender,
        receiver=receiver,
        conversation_id=conversation_id,
        reply_by=reply_by,
    )


def plan_of(message: Message) -> tuple[Value, ...] | None:
    """The ``:plan`` of an INFORM PLAN as values, or None for "no plan" (absent, ``nil`` or a failure)."""
    if message.is_failure:
        return None
    plan = message.params.get("plan")
    if type(plan) is tuple:
        return plan
    return None


def plan_steps(message: Message) -> list[tuple[PlainValue, ...]] | None:
    """The steps of an INFORM PLAN in the planner's plain form, or None for "no plan".

    >>> plan_steps(inform_plan("r1-7", [("!move", "robot1", "node1", "node6")], id="ws-32"))
    [('!MOVE', 'ROBOT1', 'NODE1', 'NODE6')]
    """
    plan = plan_of(message)
    if plan is None:
        return None
    out: list[tuple[PlainValue, ...]] = []
    for step in plan:
        plain = to_plain(step)
        if not isinstance(plain, tuple):
            raise ValidationError(f"expected each plan step to be a list, found {plain!r:.60}")
        out.append(plain)
    return out


from .codec import encode_text  # noqa: E402, F401  (used in the doctests above)
