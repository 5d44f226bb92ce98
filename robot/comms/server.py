"""The robot's own CLAMR listener, for peers (other robots, a ramp sensor, a person with nc).

The listening and per-connection bookkeeping are :func:`clamr.aio.serve`'s;
each connection becomes a :class:`Peer` named ``peerN``, and every message
it sends lands in the robot's inbox, with the peer to answer; the CPL
decides what to do with it.
"""

from __future__ import annotations

import asyncio
import itertools

from clamr.aio import ClamrServer, ClamrStream, serve

from .log import MessageLog
from .peer import Incoming, Peer

__all__ = ["PeerServer"]


class PeerServer:
    """Accept CLAMR connections on a loopback (or any) address."""

    def __init__(self, host: str, port: int, log: MessageLog, inbox: asyncio.Queue[Incoming]) -> None:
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
        self._server = await serve(self._accept, self.host, self.port, read_timeout_s=None)
        self.host, self.port = self._server.host, self._server.port
        return self.host, self.port

    async def _accept(self, stream: ClamrStream) -> None:
        peer = Peer(stream, f"peer{next(self._n)}", self.log, self.inbox)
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
