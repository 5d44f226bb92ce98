"""One connection, one robot: which robots a connection speaks for, and whether a message is theirs.

A connection that authenticated (a token, or a client certificate) speaks
for the robots it proved it is; a message on it claiming another robot's
``:sender`` is refused before anything looks at it, so that nobody can be
planned for, logged, obeyed or believed as another robot.  The workstation
and the robot's own ``--listen`` port both check this, in their own words
for what they did not do; the rule is written once, here.

Pure, like the rest of the package: who the connection is comes from the
caller (:func:`clamr.aio.auth.connection_identity` on a live stream).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from .model import AnyMessage, Conditional, Performative, Sequence
from .symbols import Symbol

__all__ = ["Identity", "sender_refusal"]


@dataclass(frozen=True)
class Identity:
    """The robots a connection may speak for (lower case), and how it came by them, for the refusal's words."""

    names: frozenset[str]
    proof: str


def _members(message: AnyMessage) -> Iterator[AnyMessage]:
    """Every message inside a complex one, at any depth (a member may carry its own ``:sender``)."""
    inner: tuple[AnyMessage, ...] = ()
    if isinstance(message, Sequence):
        inner = message.messages
    elif isinstance(message, Conditional):
        inner = (message.then,) + ((message.otherwise,) if message.otherwise is not None else ())
    for member in inner:
        yield member
        yield from _members(member)


def _found(sender: Symbol | None, where: str) -> str:
    return f":sender {sender.name}{where}" if sender is not None else "no :sender"


def sender_refusal(identity: Identity | None, message: AnyMessage, *, outcome: str,
                   unchecked: frozenset[Performative] = frozenset()) -> str | None:
    """Why ``message`` may not be served on a connection bound to ``identity``; None when it may.

    ``outcome`` ends the reason with what the refusing side did not do
    ("nothing was planned"); performatives in ``unchecked`` pass (the
    workstation never acts on an INFORM, the robot does).  A complex
    message needs a ``:sender`` of its own, and a member that names one
    must name the same robots.
    """
    if identity is None:
        return None
    if not isinstance(message, (Sequence, Conditional)) and message.performative in unchecked:
        return None
    wrong: str | None = None
    if message.sender is None or message.sender.name.lower() not in identity.names:
        wrong = _found(message.sender, "")
    else:
        for member in _members(message):
            if member.sender is not None and member.sender.name.lower() not in identity.names:
                wrong = _found(member.sender, " on a member")
                break
    if wrong is None:
        return None
    wanted = " or ".join(sorted(identity.names)) or "a robot named by the certificate"
    return (f"expected :sender {wanted} ({identity.proof}), found {wrong}; a connection speaks for one robot, "
            f"and {outcome}")
