"""What a piece of work did, and the INFORM that tells the peer who asked.

Every action, task, sequence and conditional ends in an :class:`Outcome`:
``done``, ``failed`` (with a reason and a code), ``cancelled`` (a peer's
STOP or CANCEL), or, for the members of a sequence after a failure,
``skipped``.  On the wire an outcome is a property list, so a sequence's
answer lists its members' outcomes in order, nested as the sequence was:

    (:action turn :status done :pobs 1 :executed (TURN_RIGHT) :at node3 :heading east)

The answer to the work's request is ``INFORM :action <what>`` with the
outcome as its parameters, or ``INFORM :action FAILURE`` with ``:reason``
and ``:code`` first and the rest of the outcome after them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from clamr import AnyMessage, Id, Keyword, Message, Performative, Symbol, Value

from ..lpl.pose import NodePose

__all__ = ["Outcome", "DONE", "FAILED", "CANCELLED", "SKIPPED", "inform_reply", "answer_for"]

DONE, FAILED, CANCELLED, SKIPPED = "done", "failed", "cancelled", "skipped"


@dataclass
class Outcome:
    """The end of one node of work (see the module docstring for the statuses)."""

    kind: str  # an action name, TASK, SEQUENCE or CONDITIONAL
    id: Id | None = None
    status: str = DONE
    reason: str | None = None
    code: str | None = None
    pobs: list[str] = field(default_factory=list)
    pose: NodePose | None = None
    steps: int | None = None  # TASK: plan steps carried out
    branch: str | None = None  # CONDITIONAL: then, else or none
    members: list[Outcome] = field(default_factory=list)  # SEQUENCE: every member; CONDITIONAL: its branch

    def fail(self, reason: str, code: str) -> Outcome:
        self.status, self.reason, self.code = FAILED, _one_line(reason), code
        return self

    def cancel(self, reason: str) -> Outcome:
        self.status, self.reason, self.code = CANCELLED, _one_line(reason), CANCELLED
        return self

    def params(self, *, member: bool = False) -> dict[str, Value]:
        """The outcome as CLAMR parameters; a member's also names what it was."""
        out: dict[str, Value] = {}
        if member:
            out["action"] = Symbol(self.kind.lower())
            if self.id is not None:
                out["id"] = self.id
        out["status"] = Symbol(self.status)
        if self.status == SKIPPED:
            return out
        if self.reason is not None:
            out["reason"] = self.reason
        if self.code is not None and member:
            out["code"] = Symbol(self.code)
        if self.branch is not None:
            out["branch"] = Symbol(self.branch)
        if self.steps is not None:
            out["steps"] = self.steps
        out["pobs"] = len(self.pobs)
        if not self.members or not member:
            out["executed"] = tuple(Symbol(name) for name in self.pobs)
        if self.pose is not None:
            out["at"] = Symbol(self.pose.node)
            out["heading"] = Symbol(self.pose.heading)
        if self.kind == "SEQUENCE":
            out["outcomes"] = tuple(_plist(m.params(member=True)) for m in self.members)
        elif self.kind == "CONDITIONAL" and self.members:
            out["outcome"] = _plist(self.members[0].params(member=True))
        return out


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())


def _plist(params: dict[str, Value]) -> tuple[Value, ...]:
    out: list[Value] = []
    for key, value in params.items():
        out += [Keyword(key), value]
    return tuple(out)


def inform_reply(to: AnyMessage, action: str, params: dict[str, Value], *, id: str, sender: str) -> Message:
    """``INFORM :in-reply-to <to's id> :action <action> :params (...)`` from this robot."""
    return Message(
        Performative.INFORM, action=action, params=params, id=id, sender=sender, receiver=to.sender,
        in_reply_to=to.id, conversation_id=to.conversation_id,
    )


def answer_for(to: AnyMessage, outcome: Outcome, *, id: str, sender: str) -> Message:
    """The final answer to the request behind ``outcome``: INFORM with it, or INFORM FAILURE."""
    params = outcome.params()
    if outcome.status == FAILED:
        failure: dict[str, Value] = {"reason": outcome.reason or "failed", "code": Symbol(outcome.code or FAILED),
                                     "action": Symbol(outcome.kind.lower())}
        failure.update((k, v) for k, v in params.items() if k not in failure)
        return inform_reply(to, "FAILURE", failure, id=id, sender=sender)
    return inform_reply(to, outcome.kind, params, id=id, sender=sender)
