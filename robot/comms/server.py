"""The robot's own CLAMR listener, for peers (other robots, a ramp sensor, a person with nc).

The listening and per-connection bookkeeping are :func:`clamr.aio.serve`'s;
each connection becomes a :class:`Peer` named ``peerN``, and every message
it sends lands in the robot's inbox, with the peer to answer; the CPL
decides what to do with it.  A peer that authenticated (a token, or a
client certificate) speaks for that robot only: the CPL refuses what it
sends as anyone else.
"""

from __future__ import annotations

import asyncio
import itertools
import ssl

from clamr.aio import ClamrServer, ClamrStream, serve
from clamr.aio.auth import admit, connection_identity
from clamr.auth import TokenTable

from .log import MessageLog
from .peer import Incoming, Peer

__all__ = ["PeerServer"]


class PeerServer:
    """Accept CLAMR connections on a loopback (or any) address."""

    def __init__(self, host: str, port: int, log: MessageLog, inbox: asyncio.Queue[Incoming], *,
                 tls: ssl.SSLContext | None = None, tokens: TokenTable | None = None, name: str | None = None) -> None:
        self.tls = tls
        self.tokens = tokens
        self.name = name
        self.host = host
        self.port = port
        self.log = log
        self.inbox = inbox
        self.peers: list[Peer] = []
        self._server: ClamrServer | None = None
        self._n = itertools.count(1)

    async def start(self) -> tuple[str, int]:
        """Start listening; returns the bound (host, port) (port 0 picks a free one)."""
        # Peers may stay quiet for as long as they like: no read timeout.
        self._server = await serve(self._accept, self.host, self.port, read_timeout_s=None, ssl=self.tls,
                                   max_per_host=16, line_deadline_s=30.0, name=self.name)
        self.host, self.port = self._server.host, self._server.port
        return self.host, self.port

    async def _accept(self, stream: ClamrStream) -> None:
        number = next(self._n)
        robot: str | None = None
        if self.tokens is not None:
            # Like the workstation: a peer that does not authenticate first is answered and let go, unheard.
            ids = itertools.count(1)
            robot = await admit(stream, self.tokens, next_id=lambda: f"{self.name or 'robot'}-a{number}-{next(ids)}",
                                sender=self.name)
            if robot is None:
                return
        # Bound to the robot it authenticated as, or to its client certificate's names (None: open port).
        peer = Peer(stream, f"peer{number}", self.log, self.inbox, connection_identity(stream, robot))
        self.peers.append(peer)
        try:
            await peer.wait_closed()
        finally:
            self.peers.remove(peer)
            await peer.close()

    async def close(self) -> None:
        if self._server is not None:
            await self._server.aclose()
            self._server = None
