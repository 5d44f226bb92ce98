"""The robot's link to the workstation: connect, fail over, reconnect with backoff, ask again.

"Both the INTERRAP architecture and the workstation try to establish a
connection to one another" (paper, Sec. 3): the robot keeps trying, with
exponential backoff, until a deadline, and says so while it waits. The
workstation may be a list (``HOST:PORT,HOST:PORT``): each attempt tries the
entries in turn, starting with the one that last answered, so a dead entry
costs at most one connect timeout. A link lost before the answer arrives is
re-made and the outstanding request sent again *with the same id*: the
workstation (or another replica) recognises it and answers it without
planning twice. Callers see the workstation's answer or a
:class:`CommsError`: :class:`WorkstationUnreachableError` (with the attempts
made and the time really spent), :class:`ReplyTimeoutError`, or the peer
breaking the conversation rules (never asked again: it would break them
again).
"""

from __future__ import annotations

import asyncio
import errno
import itertools
import secrets
import socket
import ssl
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from clamr import Message, Unauthorized
from clamr.aio.auth import authenticate
from clamr.aio.tls import answered_in_plain_text, speaks_tls, tls_failure

from ..errors import AuthenticationError, CommsError, WorkstationUnreachableError
from .backoff import Backoff
from .log import MessageLog
from .peer import Incoming, LinkLostError, Peer

__all__ = ["WorkstationLink", "LinkConfig", "parse_address", "parse_addresses", "connect_error_reason"]


def parse_address(text: str) -> tuple[str, int]:
    """``"127.0.0.1:7777"`` -> ``("127.0.0.1", 7777)``."""
    host, sep, port = text.strip().rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise CommsError(f"expected HOST:PORT such as 127.0.0.1:7777, found {text!r}")
    return host.strip("[]"), int(port)


def parse_addresses(text: str) -> list[tuple[str, int]]:
    """``"a:1,b:2"`` -> ``[("a", 1), ("b", 2)]``: workstations to try in this order."""
    parts = text.split(",")
    if any(not p.strip() for p in parts):
        raise CommsError(f"expected HOST:PORT or a comma-separated list HOST:PORT,HOST:PORT, found {text!r}")
    return [parse_address(p) for p in parts]


def connect_error_reason(exc: BaseException, connect_timeout_s: float) -> str:
    """Why a connection attempt failed, in a person's words."""
    if isinstance(exc, TimeoutError):
        return f"no answer within {connect_timeout_s:g} s"
    if isinstance(exc, ConnectionRefusedError):
        return "connection refused"
    if isinstance(exc, socket.gaierror):
        return f"unknown host: {exc.strerror or exc}"
    if isinstance(exc, OSError) and exc.errno is not None:
        words = {errno.EHOSTUNREACH: "host unreachable", errno.ENETUNREACH: "network unreachable",
                 errno.ECONNRESET: "connection reset", errno.ECONNABORTED: "connection aborted"}
        return words.get(exc.errno, (exc.strerror or str(exc)).lower())
    return str(exc) or type(exc).__name__


@dataclass(frozen=True)
class LinkConfig:
    """How hard to try: per-attempt connect timeout, patience per outage, reply wait, resends."""

    connect_timeout_s: float = 2.0
    give_up_after_s: float = 10.0
    reply_timeout_s: float = 30.0
    backoff: Backoff = field(default_factory=Backoff)
    #: How many times one request is sent again after its link was lost.
    max_resends: int = 8
    #: TLS towards the workstation (None: plain TCP), and the token to AUTHENTICATE with (None: none sent).
    ssl: ssl.SSLContext | None = None
    token: str | None = None


class _Outage:
    """One spell without a working link: attempts made, time spent, and when to give up."""

    def __init__(self, config: LinkConfig, now: float, patience_s: float) -> None:
        self.started = now
        self.patience_s = patience_s
        self.deadline = now + patience_s
        self.attempts = 0
        self.delays: Iterator[float] = config.backoff.delays()
        self.last_error = "no attempt made"
        #: Whether a plain link closed unanswered made us ask the port if it speaks TLS.
        self.probed = False


class WorkstationLink:
    """A reconnecting, failing-over CLAMR client to one workstation or a list of them."""

    def __init__(
        self,
        address: str,
        robot_id: str,
        config: LinkConfig | None = None,
        log: MessageLog | None = None,
        inbox: asyncio.Queue[Incoming] | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.addresses = [f"{h}:{p}" for h, p in parse_addresses(address)]
        self._endpoints = parse_addresses(address)
        self.address = ",".join(self.addresses)
        self.robot_id = robot_id.lower()
        self.config = config or LinkConfig()
        self.log = log or MessageLog()
        self.inbox = inbox
        self.notify = notify or (lambda text: None)
        self.peer: Peer | None = None
        self.peer_address: str | None = None
        #: Connections made, connection attempts that failed (one per address tried), requests sent again.
        self.connects = 0
        self.failed_attempts = 0
        self.resends = 0
        #: Called as ``listener(failed_attempts, error)`` after each refused or timed-out connect.
        self.attempt_listeners: list[Callable[[int, str], None]] = []
        self._preferred = 0  # the entry that answered last: tried first
        #: Names this run of the robot in its message ids: a workstation remembers (sender, id)
        #: for a while, and a restarted robot must not reuse an id for a different request.
        self.run_tag = secrets.token_hex(3)
        self._ids = itertools.count(1)
        self._lock = asyncio.Lock()

    def next_id(self) -> str:
        """A fresh message id, ``r1-<run>-1``, ``r1-<run>-2`` ... (robot1 -> r1; ``<run>`` is :attr:`run_tag`)."""
        digits = "".join(ch for ch in self.robot_id if ch.isdigit()) or "0"
        return f"r{digits}-{self.run_tag}-{next(self._ids)}"

    @property
    def connected(self) -> bool:
        return self.peer is not None and not self.peer.closed

    def _outage(self, patience_s: float | None = None) -> _Outage:
        patience = self.config.give_up_after_s if patience_s is None else patience_s
        return _Outage(self.config, asyncio.get_running_loop().time(), patience)

    async def connect(self, give_up_after_s: float | None = None) -> Peer:
        """Connect (or reuse the live connection), retrying with backoff until the deadline."""
        return await self._connected(self._outage(give_up_after_s))

    async def _connected(self, outage: _Outage) -> Peer:
        async with self._lock:
            if self.peer is not None and not self.peer.closed:
                return self.peer
            while True:
                peer = await self._try_each(outage)
                if peer is not None:
                    return peer
                await self._wait_to_retry(outage)

    async def _try_each(self, outage: _Outage) -> Peer | None:
        """One attempt: every address once, the last one that answered first."""
        count = len(self._endpoints)
        failures: list[str] = []
        for k in range(count):
            index = (self._preferred + k) % count
            host, port = self._endpoints[index]
            name = self.addresses[index]
            tls = {"ssl": self.config.ssl, "server_hostname": host} if self.config.ssl is not None else {}
            try:
                reader, writer = await asyncio.wait_for(asyncio.open_connection(host, port, **tls),  # type: ignore[arg-type]
                                                        self.config.connect_timeout_s)
            except ssl.SSLError as exc:  # an untrusted certificate: trying again would not change it
                if answered_in_plain_text(exc):
                    raise AuthenticationError(f"the workstation at {name} does not speak TLS (it answered in plain "
                                              f"text): drop --tls-ca, or give the workstation --tls-cert and "
                                              f"--tls-key") from exc
                raise AuthenticationError(f"workstation {name}: {tls_failure(exc)}; check --tls-ca") from exc
            except (TimeoutError, OSError) as exc:
                self.failed_attempts += 1
                reason = connect_error_reason(exc, self.config.connect_timeout_s)
                failures.append(f"{name} ({reason})")
                outage.last_error = reason
                for listener in self.attempt_listeners:
                    listener(self.failed_attempts, reason)
                continue
            self.connects += 1
            self._preferred = index
            self.peer = Peer.over(reader, writer, f"workstation {name}", self.log, self.inbox)
            self.peer_address = name
            if self.config.token is not None:
                await self._authenticate(self.peer)
            if failures:
                self.notify(f"workstation {', '.join(failures)} unreachable; using {name}")
            elif outage.attempts:
                spent = asyncio.get_running_loop().time() - outage.started
                self.notify(f"workstation {name} reached after {outage.attempts + 1} attempts in {spent:.1f} s")
            return self.peer
        outage.attempts += 1
        outage.last_error = ", ".join(failures) if count > 1 else outage.last_error
        return None

    async def _authenticate(self, peer: Peer) -> None:
        """AUTHENTICATE before anything else; a refusal is final (never retried)."""
        assert self.config.token is not None
        try:
            await authenticate(peer.client, self.robot_id, self.config.token, timeout_s=self.config.reply_timeout_s)
        except Unauthorized as exc:
            await self._drop(peer)
            why = peer.tls_failure
            if why is None and peer.messages_in == 0 and self.config.ssl is not None:
                # A workstation answers every AUTHENTICATE, if only to refuse it; closing a fresh TLS
                # connection unanswered is what its TLS layer does to a client certificate it does not accept.
                why = "it closed the TLS connection without answering AUTHENTICATE, as it does when it does not " \
                      "accept our client certificate"
            raise AuthenticationError(f"{peer.name} refused the connection: {why}; check --tls-cert and --tls-key"
                                      if why else f"{peer.name}: {exc}") from exc

    async def _wait_to_retry(self, outage: _Outage) -> None:
        """Say why and how long until the next attempt, and wait; give up past the outage's patience."""
        loop = asyncio.get_running_loop()
        delay = next(outage.delays)
        if loop.time() + delay > outage.deadline:
            spent = loop.time() - outage.started
            where = self.address if len(self.addresses) == 1 else f"any of {self.address}"
            raise WorkstationUnreachableError(
                f"expected a workstation at {where}, found none after {outage.attempts} "
                f"attempt{'s' * (outage.attempts != 1)} over {spent:.1f} s (last error: {outage.last_error})"
            )
        subject = (f"workstation {self.address} unreachable ({outage.last_error})" if len(self.addresses) == 1
                   else f"workstations {outage.last_error} unreachable")
        self.notify(f"{subject}; retrying, attempt {outage.attempts + 1}, next in {delay:.1f} s")
        await asyncio.sleep(delay)

    async def request(self, message: Message, timeout_s: float | None = None) -> Message:
        """Send a request and return the workstation's final INFORM.

        When the link is lost before the answer (the workstation restarted,
        a replica died, the link was cut), the link is re-made and the same
        message, same id and all, is sent again: the workstation answers a
        request it has seen with the reply it made for it, so nothing is
        planned twice. A connection that is lost before anything came back
        on it counts as a failed attempt of the same outage (a load balancer
        with no workstation behind it accepts and closes at once).
        """
        timeout = self.config.reply_timeout_s if timeout_s is None else timeout_s
        outage = self._outage()
        resends = 0
        while True:
            peer = await self._connected(outage)
            heard = peer.messages_in
            endpoint = self._endpoints[self._preferred]
            try:
                return await peer.request(message, timeout)
            except LinkLostError as exc:
                await self._drop(peer)
                if peer.tls_failure is not None and peer.messages_in == 0:
                    raise AuthenticationError(f"{peer.name} refused the connection: {peer.tls_failure}; check "
                                              "--tls-cert and --tls-key") from exc
                if peer.messages_in == 0 and self.config.ssl is None and not outage.probed:
                    outage.probed = True     # asked once an outage: a TLS port stays one
                    if await speaks_tls(*endpoint, timeout_s=self.config.connect_timeout_s):
                        raise AuthenticationError(f"the workstation at {endpoint[0]}:{endpoint[1]} speaks TLS: "
                                                  f"give --tls-ca") from exc
                if resends >= self.config.max_resends:
                    raise CommsError(f"expected an answer to {message.id}, found the link lost "
                                     f"{resends + 1} times before it came (last: {exc})") from exc
                resends += 1
                self.resends += 1
                if peer.messages_in > heard:  # it had answered on this link: the link worked until now
                    outage = self._outage()
                    self.notify(f"link to {peer.name} lost before the answer to {message.id}; "
                                f"reconnecting to send it again with the same id")
                else:
                    outage.attempts += 1
                    why = "closed the connection before answering"
                    if self.config.ssl is not None:
                        why = ("closed the TLS connection before answering, as a workstation does that does not "
                               "accept our client certificate (check --tls-cert and --tls-key)")
                    outage.last_error = why if len(self.addresses) == 1 else f"{peer.name.split()[-1]} ({why})"
                    await self._wait_to_retry(outage)

    async def _drop(self, peer: Peer) -> None:
        await peer.close()
        if self.peer is peer:
            self.peer = None
            self.peer_address = None

    async def close(self) -> None:
        if self.peer is not None:
            await self.peer.close()
            self.peer = None
