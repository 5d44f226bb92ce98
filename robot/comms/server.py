"""The robot's own CLAMR listener, for peers (other robots, a ramp sensor, a person with nc).

Every message a peer sends lands in the robot's inbox, with the peer to
answer; the CPL decides what to do with it.
"""

from __future__ import annotations

import asyncio
import itertools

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
        self._server: asyncio.base_events.Server | None = None
        self._n = itertools.count(1)

    async def start(self) -> tuple[str, int]:
        """Start listening; returns the bound (host, port) (port 0 picks a free one)."""
        self._server = await asyncio.start_server(self._accept, self.host, self.port)
        sock = self._server.sockets[0].getsockname()
        self.host, self.port = sock[0], sock[1]
        return self.host, self.port

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = Peer(reader, writer, f"peer{next(self._n)}", self.log, self.inbox)
        self.peers.append(peer)
        peer.start()
        try:
            await peer.wait_closed()
        except asyncio.CancelledError:
            pass
        finally:
            if peer in self.peers:
                self.peers.remove(peer)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            for peer in list(self.peers):
                await peer.close()
            await self._server.wait_closed()
            self._server = None
