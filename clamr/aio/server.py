"""A listening CLAMR server: :func:`serve` and the :class:`ClamrServer` it returns.

One handler task per connection, in the hypercorn style: the server
accepts, wraps the socket in a :class:`~clamr.aio.ClamrStream`, calls the
handler, and always closes the stream afterwards.  Closing the server
closes every connection with it, so none outlives it.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from collections.abc import Awaitable, Callable
from ssl import SSLContext
from types import TracebackType

from ..codec import DEFAULT_MAX_DEPTH
from ..constructors import inform_failure
from ..errors import ClamrConnectionClosed
from ..framing import DEFAULT_MAX_LINE_BYTES
from .stream import ClamrStream

__all__ = ["ClamrServer", "serve"]

_log = logging.getLogger("clamr.aio")


class ClamrServer:
    """A listening CLAMR server: one handler task per connection, closed as a whole.

    ``aclose()`` (or leaving ``async with``) stops listening, cancels the
    handlers still running and waits for them, so no connection outlives
    the server.  With ``max_per_host``, a connection beyond that many from
    one address is answered ``INFORM FAILURE :code limit`` and closed
    without reaching the handler (a flood from one peer cannot starve the
    rest).
    """

    def __init__(self, *, max_per_host: int | None = None, name: str | None = None) -> None:
        self.server: asyncio.base_events.Server | None = None
        self.max_per_host = max_per_host
        self.name = name
        #: Connections refused for being over ``max_per_host``.
        self.refused = 0
        self._tasks: set[asyncio.Task[None]] = set()
        self._streams: set[ClamrStream] = set()
        self._per_host: dict[str, int] = {}

    @property
    def sockets(self) -> tuple[socket.socket, ...]:
        assert self.server is not None
        return tuple(self.server.sockets)

    @property
    def host(self) -> str:
        return str(self.sockets[0].getsockname()[0])

    @property
    def port(self) -> int:
        """The real port (useful when started with port 0)."""
        return int(self.sockets[0].getsockname()[1])

    @property
    def connections(self) -> int:
        """Connections being served right now."""
        return len(self._tasks)

    @property
    def handlers(self) -> tuple[asyncio.Task[None], ...]:
        """The tasks serving connections right now (to wait for them to end)."""
        return tuple(self._tasks)

    @property
    def streams(self) -> tuple[ClamrStream, ...]:
        """The streams of the connections being served right now (e.g. to :meth:`ClamrStream.abort` them)."""
        return tuple(self._streams)

    def accept(self, handler: Callable[[ClamrStream], Awaitable[None]], stream: ClamrStream) -> asyncio.Task[None]:
        """Serve ``stream`` with ``handler`` in a task this server owns (and cancels on :meth:`aclose`)."""
        host = _host_of(stream.peername)
        if self.max_per_host is not None and self._per_host.get(host, 0) >= self.max_per_host:
            self.refused += 1
            task = asyncio.ensure_future(self._refuse(stream, host))
        else:
            self._per_host[host] = self._per_host.get(host, 0) + 1
            task = asyncio.ensure_future(self._run(handler, stream))
            task.add_done_callback(lambda _: self._left(host))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        return task

    def _left(self, host: str) -> None:
        count = self._per_host.get(host, 1) - 1
        if count > 0:
            self._per_host[host] = count
        else:
            self._per_host.pop(host, None)

    async def _refuse(self, stream: ClamrStream, host: str) -> None:
        """Say why, once, and close: the peer learns it hit the cap instead of seeing a bare close."""
        try:
            async with asyncio.timeout(2.0):
                await stream.send(inform_failure(
                    None, sender=self.name, code="limit",
                    reason=f"limit: expected at most {self.max_per_host} connections from {host} at once, found "
                           "more; close one first",
                ))
        except (ClamrConnectionClosed, TimeoutError):
            pass
        finally:
            stream.abort()

    async def _run(self, handler: Callable[[ClamrStream], Awaitable[None]], stream: ClamrStream) -> None:
        """One connection, its stream closed afterwards.

        A handler that raises ends its own connection only (logged).  A
        cancellation (the server closing) is not swallowed: the stream is
        closed, or aborted if closing is itself cancelled, and the task ends
        cancelled; :meth:`aclose` collects it.
        """
        self._streams.add(stream)
        try:
            await handler(stream)
        except Exception:  # one bad connection must not take the server down
            _log.exception("CLAMR handler for %s failed", stream.peername)
        finally:
            try:
                await stream.aclose()
            except BaseException:
                stream.abort()
                raise
            finally:
                self._streams.discard(stream)

    async def serve_forever(self) -> None:
        assert self.server is not None
        await self.server.serve_forever()

    def close(self) -> None:
        """Stop accepting connections; the ones being served go on (see :meth:`aclose`)."""
        if self.server is not None:
            self.server.close()

    async def aclose(self, *, grace_s: float = 0.0) -> None:
        """Stop listening, give the handlers ``grace_s`` to finish on their own, cancel the rest, wait."""
        self.close()
        if grace_s > 0 and self._tasks:
            await asyncio.wait(list(self._tasks), timeout=grace_s)
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        if tasks:
            await asyncio.gather(*tasks, return_exceptions=True)
        if self.server is not None:
            await self.server.wait_closed()

    async def __aenter__(self) -> ClamrServer:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()


async def serve(
    handler: Callable[[ClamrStream], Awaitable[None]],
    host: str = "127.0.0.1",
    port: int = 0,
    *,
    read_timeout_s: float | None = 300.0,
    write_timeout_s: float | None = None,
    max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
    max_depth: int = DEFAULT_MAX_DEPTH,
    ssl: SSLContext | None = None,
    ssl_handshake_timeout_s: float = 10.0,
    max_per_host: int | None = None,
    line_deadline_s: float | None = None,
    name: str | None = None,
    reuse_port: bool = False,
) -> ClamrServer:
    """Start a TCP server calling ``await handler(stream)`` once per connection.

    The stream is always closed when the handler returns or raises
    (``finally: close``).  ``port=0`` picks a free port: read ``server.port``.
    An exception escaping the handler ends that connection only.

    With ``ssl`` (see :mod:`clamr.aio.tls`) the server speaks TLS only; a
    peer that does not finish its handshake within
    ``ssl_handshake_timeout_s`` is dropped before any handler sees it.
    ``max_per_host`` caps connections from one address, ``line_deadline_s``
    bounds a started line (see :class:`ClamrStream`); ``name`` is the
    ``:sender`` of the server's own refusals. ``reuse_port`` sets
    ``SO_REUSEPORT``, so that several processes can listen on one port and
    the kernel spreads the connections between them.
    """
    srv = ClamrServer(max_per_host=max_per_host, name=name)

    def on_connect(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        # A plain function, not a coroutine: the connection's task is the
        # server's own, so its cancellation is collected by aclose() rather
        # than reported by asyncio's stream callback.
        srv.accept(handler, ClamrStream(
            reader, writer, read_timeout_s=read_timeout_s, write_timeout_s=write_timeout_s,
            max_line_bytes=max_line_bytes, max_depth=max_depth, line_deadline_s=line_deadline_s,
        ))

    srv.server = await asyncio.start_server(
        on_connect, host, port, limit=max_line_bytes + 2, ssl=ssl,
        ssl_handshake_timeout=ssl_handshake_timeout_s if ssl is not None else None,
        reuse_port=reuse_port or None,
    )
    return srv


def _host_of(peername: object) -> str:
    return str(peername[0]) if isinstance(peername, tuple) and peername else str(peername)


