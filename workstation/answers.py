"""Recent answers by (sender, id), so that asking again never plans again.

A robot that loses its link before the answer arrives cannot tell whether
its request was planned, so it asks again with the same ``:id`` on a new
connection (perhaps to another replica behind a load balancer). The
workstation keeps the replies it sent, keyed by the request's ``:sender``
and ``:id``, together with a fingerprint of what was asked:

- the same request again, answered already: the identical reply, with no
  problem file and no planner run;
- the same request again while the first is still being planned: it waits
  for the first one's reply (it joins it);
- the same id with a different request: a ``duplicate-id`` failure, because
  the robot has confused two of its requests and must not be given the
  other one's plan.

The memory is bounded three ways: a number of answers, their size in bytes
and their age. A kept answer is held as the reply's encoded line, one bytes
object (exact to count, and nothing for the garbage collector to traverse:
a cache of message objects, with a tuple per plan step, made every full
collection of the server slower as it grew); it is decoded again when sent. Only answers that
would be the same if planned again are kept: a plan, "no plan", a timeout or
a refusal of the request itself. A transient failure (busy, shutting down,
a crashed planner, a work directory that could not be written) is forgotten
once sent, so asking again plans again.

With several server processes on one port (``--processes``) each process
also writes its kept answers to a :class:`~workstation.shared_answers.SharedAnswers`
store and looks there for requests it has not seen itself, so a resend
that the kernel hands to another process gets the same reply (see that
module for a request planned by two processes at once).
"""

from __future__ import annotations

import asyncio
import collections
import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import clamr
from workstation.shared_answers import SharedAnswers

__all__ = ["RecentAnswers", "Claim", "fingerprint", "KEPT_FAILURES", "DEFAULT_MAX_ANSWERS",
           "DEFAULT_MAX_BYTES", "DEFAULT_MAX_AGE_S"]

DEFAULT_MAX_ANSWERS = 10_000
DEFAULT_MAX_BYTES = 64 * 1024 * 1024
DEFAULT_MAX_AGE_S = 600.0
#: Failure codes whose answer a second planning run would repeat, so they are kept too.
KEPT_FAILURES = frozenset({"no-plan", "timeout", "bad-request", "unknown-domain"})
#: What one kept answer costs besides its encoded reply: key, fingerprint, bookkeeping.
_ENTRY_OVERHEAD_BYTES = 256

Key = tuple[str, str]
#: One kept answer: (fingerprint, encoded reply line, size counted against the byte bound, when answered).
#: A tuple of bytes and numbers, so the cyclic garbage collector stops tracking it after one look: ten
#: thousand kept answers as objects were ten thousand more for every full collection to walk (issue 25).
_Kept = tuple[bytes, bytes, int, float]


def fingerprint(problem_text: str) -> bytes:
    """What was asked, as a short digest of the problem text the request became."""
    return hashlib.blake2b(problem_text.encode("ascii", "replace"), digest_size=16).digest()


@dataclass(eq=False)
class _Entry:
    fingerprint: bytes
    #: Done once answered; requests that joined wait on it. Dropped when the answer is kept.
    reply: asyncio.Future[clamr.AnyMessage] | None = field(default_factory=asyncio.Future)
    #: The kept answer: the reply's encoded line.
    line: bytes = b""
    size: int = 0
    answered_at: float = 0.0
    #: Copies of the request waiting for this entry's reply now (a resend on another connection):
    #: while there are any, the first request is not cancelled when its own connection closes.
    joiners: int = 0

    @property
    def answered(self) -> bool:
        return self.reply is None or self.reply.done()


@dataclass(frozen=True)
class Claim:
    """What :meth:`RecentAnswers.claim` found for a request.

    ``kind`` is ``"new"`` (the caller plans it and must :meth:`~RecentAnswers.settle`
    the claim), ``"answered"`` (``reply`` is the reply to send again),
    ``"joined"`` (await ``pending`` for the first request's reply) or
    ``"conflict"`` (the id was used for another request ``age_s`` ago).
    """

    kind: str
    key: Key
    entry: _Entry
    age_s: float = 0.0

    @property
    def reply(self) -> clamr.AnyMessage:
        """The reply sent before (an ``"answered"`` claim)."""
        if self.entry.reply is not None:
            return self.entry.reply.result()
        return clamr.decode(self.entry.line)

    @property
    def pending(self) -> asyncio.Future[clamr.AnyMessage]:
        """The reply to come (a ``"joined"`` claim)."""
        assert self.entry.reply is not None
        return self.entry.reply


class RecentAnswers:
    """The answers of the last requests, bounded in count, bytes and age."""

    def __init__(self, max_answers: int = DEFAULT_MAX_ANSWERS, max_bytes: int = DEFAULT_MAX_BYTES,
                 max_age_s: float = DEFAULT_MAX_AGE_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.max_answers = max_answers
        self.max_bytes = max_bytes
        self.max_age_s = max_age_s
        self.clock = clock
        self._planning: dict[Key, _Entry] = {}
        self._kept: collections.OrderedDict[Key, _Kept] = collections.OrderedDict()  # oldest first
        self.bytes = 0
        #: Counters for STATUS: answers sent again, requests that joined one in progress, id conflicts.
        self.repeated = 0
        self.joined = 0
        self.conflicts = 0
        #: The store shared with the other server processes on the port, if any (see the module).
        self.shared: SharedAnswers | None = None

    @property
    def enabled(self) -> bool:
        return self.max_answers > 0 and self.max_bytes > 0 and self.max_age_s > 0

    def __len__(self) -> int:
        return len(self._kept)

    @staticmethod
    def key(message: clamr.Message) -> Key | None:
        """The request's identity, or None for a request without a sender (nothing to tell it apart by)."""
        if message.sender is None or message.id is None:
            return None
        return (str(message.sender).lower(), str(message.id))

    def claim(self, key: Key, print_: bytes) -> Claim:
        """Look the request up; a ``"new"`` claim reserves the key until it is settled."""
        self._expire()
        entry = self._planning.get(key)
        if entry is None and (kept := self._kept.get(key)) is not None:
            entry = _Entry(kept[0], reply=None, line=kept[1], size=kept[2], answered_at=kept[3])
        if entry is None and self.shared is not None:
            stored = self.shared.get(key)  # answered by another process on the port
            if stored is not None:
                entry = _Entry(stored[0], reply=None, line=stored[1], size=len(stored[1]), answered_at=stored[2])
        if entry is None:
            entry = _Entry(print_)
            self._planning[key] = entry
            return Claim("new", key, entry)
        if entry.fingerprint != print_:
            self.conflicts += 1
            age = self.clock() - entry.answered_at if entry.answered else 0.0
            return Claim("conflict", key, entry, age)
        if entry.answered:
            self.repeated += 1
            return Claim("answered", key, entry)
        self.joined += 1
        entry.joiners += 1  # the joiner calls leave() once it has its reply or gives up
        return Claim("joined", key, entry)

    @staticmethod
    def leave(claim: Claim) -> None:
        """A ``"joined"`` claim's request no longer waits for the reply."""
        claim.entry.joiners = max(0, claim.entry.joiners - 1)

    @staticmethod
    def awaited(claim: Claim) -> bool:
        """Whether another copy of a ``"new"`` claim's request waits for its reply."""
        return claim.entry.joiners > 0

    def settle(self, claim: Claim, reply: clamr.AnyMessage, keep: bool) -> clamr.AnyMessage:
        """The request of a ``"new"`` claim was answered with ``reply``; returns the reply to send.

        Requests that joined it get the same reply; it is kept for later
        ones when ``keep`` (see :data:`KEPT_FAILURES`) and memory allows.
        With a shared store, the reply to send is the one stored first, by
        whichever process planned the request first (usually ``reply``).
        """
        return self.settle_encoded(claim, reply, keep)[0]

    def settle_encoded(self, claim: Claim, reply: clamr.AnyMessage, keep: bool) -> tuple[clamr.AnyMessage, bytes]:
        """:meth:`settle`, also returning the reply's encoded line when it was kept (else ``b""``).

        A kept reply is encoded once, here, and that line is what is written
        to the robot too: the server never encodes the same answer twice.
        With a shared store this waits for its lock file (:meth:`settle_soon`
        is the event loop's way).
        """
        line = clamr.encode(reply) if keep and self.enabled else b""
        if line and self.shared is not None:
            stored = self.shared.put_first(claim.key, claim.entry.fingerprint, line)
            if stored != line:
                line, reply = stored, clamr.decode(stored)
        return self._settled(claim, reply, line)

    async def settle_soon(self, claim: Claim, reply: clamr.AnyMessage,
                          keep: bool) -> tuple[clamr.AnyMessage, bytes]:
        """:meth:`settle_encoded` without holding up the event loop for the shared store's lock.

        With the lock free (or no shared store) it returns without suspending;
        else the answer is written with the next batch (see
        :meth:`~workstation.shared_answers.SharedAnswers.put_first_soon`), and
        until then a copy of the request asked in this process joins it.
        """
        line = clamr.encode(reply) if keep and self.enabled else b""
        if line and self.shared is not None:
            stored = await self.shared.put_first_soon(claim.key, claim.entry.fingerprint, line)
            if stored != line:
                line, reply = stored, clamr.decode(stored)
        return self._settled(claim, reply, line)

    def _settled(self, claim: Claim, reply: clamr.AnyMessage, line: bytes) -> tuple[clamr.AnyMessage, bytes]:
        """The claim's reply is ``reply`` (kept as ``line`` unless that is empty): joiners get it, later copies too."""
        entry = claim.entry
        if self._planning.get(claim.key) is entry:
            del self._planning[claim.key]
        if not line:
            if entry.reply is not None and not entry.reply.done():
                entry.reply.set_result(reply)
            return reply, line
        # The line first: a joiner resumes after this and sends the same bytes.
        entry.line = line
        if entry.reply is not None and not entry.reply.done():
            entry.reply.set_result(reply)
        entry.reply = None  # the joiners have it; later copies decode the line
        entry.size = len(entry.line) + _ENTRY_OVERHEAD_BYTES
        entry.answered_at = self.clock()
        self._kept[claim.key] = (entry.fingerprint, line, entry.size, entry.answered_at)
        self.bytes += entry.size
        self._expire()
        return reply, line

    def abandon(self, claim: Claim) -> None:
        """The request of a ``"new"`` claim ended without an answer (the server is stopping)."""
        if self._planning.get(claim.key) is claim.entry:
            del self._planning[claim.key]
        if claim.entry.reply is not None and not claim.entry.reply.done():
            claim.entry.reply.cancel()

    def _expire(self) -> None:
        kept = self._kept
        if not kept:
            return
        oldest = self.clock() - self.max_age_s
        while kept:
            key, (_, _, size, answered_at) = next(iter(kept.items()))
            if len(kept) <= self.max_answers and self.bytes <= self.max_bytes and answered_at >= oldest:
                return
            del kept[key]
            self.bytes -= size
