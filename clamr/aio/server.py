"""A listening CLAMR server: :func:`serve` and the :class:`ClamrServer` it returns.

One handler task per connection, in the hypercorn style: the server
accepts, wraps the socket in a :class:`~clamr.aio.ClamrStream`, calls the
handler, and always closes the stream afterwards.  Closing the server
closes every connection with it, so none outlives it.

A server may also take its connections from another process instead of
listening (``serve(..., handed_from=channel)``): that process accepts and
sends each socket down a Unix socket pair (:func:`handoff_channel`,
:func:`hand_over`), and from there on the connection is set up exactly as
an accepted one, its TLS handshake included.  That lets one process choose
which of several servers takes each connection.
"""

from __future__ import annotations

import asyncio
import logging
import os
import socket
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from ssl import SSLContext
from types import TracebackType

from ..codec import DEFAULT_MAX_DEPTH
from ..constructors import inform_failure
from ..errors import ClamrConnectionClosed
from ..framing import DEFAULT_MAX_LINE_BYTES
from .stream import ClamrStream

__all__ = ["ClamrServer", "serve", "handoff_channel", "hand_over"]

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

    def __init__(self, *, max_per_host: int | None = None, name: str | None = None,
                 address: tuple[str, int] | None = None) -> None:
        self.server: asyncio.base_events.Server | None = None
        self.max_per_host = max_per_host
        self.name = name
        #: Connections refused for being over ``max_per_host``.
        self.refused = 0
        #: Connections handed over by another process (``serve(handed_from=...)``), and connections
        #: ended: served, refused, or handed over but never set up (a failed TLS handshake).
        self.handed = 0
        self.ended = 0
        #: Called with ``(handed, ended)`` after either changes (the handing process reads the load from it).
        self.on_tally: Callable[[int, int], None] | None = None
        self._address = address
        self._handoff: _Handoff | None = None
        self._stopped = asyncio.Event()
        self._tasks: set[asyncio.Task[None]] = set()
        self._streams: set[ClamrStream] = set()
        self._per_host: dict[str, int] = {}

    @property
    def sockets(self) -> tuple[socket.socket, ...]:
        """The listening sockets (none when the connections are handed over)."""
        if self.server is None and self._address is not None:
            return ()
        assert self.server is not None
        return tuple(self.server.sockets)

    @property
    def host(self) -> str:
        return self._address[0] if self._address is not None else str(self.sockets[0].getsockname()[0])

    @property
    def port(self) -> int:
        """The real port (useful when started with port 0); handed over: the port of the process that accepts."""
        return self._address[1] if self._address is not None else int(self.sockets[0].getsockname()[1])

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
        task.add_done_callback(lambda _: self._count(ended=1))
        return task

    def _count(self, *, handed: int = 0, ended: int = 0) -> None:
        self.handed += handed
        self.ended += ended
        if self.on_tally is not None:
            self.on_tally(self.handed, self.ended)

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
        if self.server is None:
            await self._stopped.wait()
            return
        await self.server.serve_forever()

    def close(self) -> None:
        """Stop accepting connections; the ones being served go on (see :meth:`aclose`)."""
        if self.server is not None:
            self.server.close()
        if self._handoff is not None:
            self._handoff.stop()
        self._stopped.set()

    async def aclose(self, *, grace_s: float = 0.0) -> None:
        """Stop listening, give the handlers ``grace_s`` to finish on their own, cancel the rest, wait."""
        self.close()
        if self._handoff is not None:
            await self._handoff.drop_setups()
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


@dataclass(frozen=True)
class _Setup:
    """How every connection of one server is set up, accepted or handed over: one place for both."""

    server: ClamrServer
    handler: Callable[[ClamrStream], Awaitable[None]]
    read_timeout_s: float | None
    write_timeout_s: float | None
    max_line_bytes: int
    max_depth: int
    line_deadline_s: float | None
    ssl: SSLContext | None
    ssl_handshake_timeout_s: float

    @property
    def handshake_timeout(self) -> float | None:
        return self.ssl_handshake_timeout_s if self.ssl is not None else None

    def protocol(self) -> asyncio.StreamReaderProtocol:
        """A new connection's protocol, as :func:`asyncio.start_server` makes it, calling :meth:`connected`."""
        loop = asyncio.get_running_loop()
        return asyncio.StreamReaderProtocol(asyncio.StreamReader(limit=self.max_line_bytes + 2, loop=loop),
                                            self.connected, loop=loop)

    def connected(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        # A plain function, not a coroutine: the connection's task is the
        # server's own, so its cancellation is collected by aclose() rather
        # than reported by asyncio's stream callback.
        self.server.accept(self.handler, ClamrStream(
            reader, writer, read_timeout_s=self.read_timeout_s, write_timeout_s=self.write_timeout_s,
            max_line_bytes=self.max_line_bytes, max_depth=self.max_depth, line_deadline_s=self.line_deadline_s,
        ))


class _Handoff:
    """Takes the sockets another process sends down ``channel`` and sets each up as an accepted one.

    One descriptor a message (:func:`hand_over`). Each is counted in the
    server's ``handed`` when it arrives, and in its ``ended`` when its
    connection ends, or at once if its set-up fails (a TLS handshake that
    fails or times out), so ``handed - ended`` is exactly the connections
    this process holds. The end of the channel (the other process gone)
    stops the taking; the connections already here go on.
    """

    #: Messages taken in one wake-up at most, so that a burst of connections does not hold the loop.
    BATCH = 64

    def __init__(self, setup: _Setup, channel: socket.socket) -> None:
        self.setup = setup
        self.channel: socket.socket | None = channel
        self.setups: set[asyncio.Task[None]] = set()
        self._loop = asyncio.get_running_loop()
        channel.setblocking(False)
        os.set_inheritable(channel.fileno(), False)
        self._loop.add_reader(channel.fileno(), self._receive)

    def stop(self) -> None:
        if self.channel is not None:
            self._loop.remove_reader(self.channel.fileno())
            self.channel.close()
            self.channel = None

    async def drop_setups(self) -> None:
        """Cancel the set-ups still under way (their sockets are closed and counted), and wait for them."""
        for task in list(self.setups):
            task.cancel()
        if self.setups:
            await asyncio.gather(*self.setups, return_exceptions=True)

    def _receive(self) -> None:
        for _ in range(self.BATCH):
            if self.channel is None:
                return
            try:
                data, fds, _, _ = socket.recv_fds(self.channel, 16, 16)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                _log.warning("the channel of handed-over connections failed (%s); taking no more", exc)
                self.stop()
                return
            if not data and not fds:
                self.stop()  # the handing process closed its end
                return
            for fd in fds:
                os.set_inheritable(fd, False)
                task = asyncio.ensure_future(self._set_up(fd))
                self.setups.add(task)
                task.add_done_callback(self.setups.discard)
            self.setup.server._count(handed=len(fds))

    async def _set_up(self, fd: int) -> None:
        """The handed socket set up as :func:`asyncio.start_server` sets up an accepted one."""
        done = False
        sock: socket.socket | None = None
        try:
            sock = socket.socket(fileno=fd)
            await self._loop.connect_accepted_socket(
                self.setup.protocol, sock, ssl=self.setup.ssl, ssl_handshake_timeout=self.setup.handshake_timeout)
            done = True
        except Exception as exc:  # one connection's failed handshake must not take the server down
            _log.debug("a handed-over connection was not set up: %s", exc)
        finally:
            if not done:
                if sock is not None:
                    sock.close()
                else:
                    os.close(fd)
                self.setup.server._count(ended=1)


def handoff_channel() -> tuple[socket.socket, socket.socket]:
    """A Unix socket pair to hand connections over on: keep the first end, give the second to the serving process.

    Sequenced packets, one a socket. Both ends are non-blocking, so a send
    on a full channel fails at once instead of waiting (see
    :func:`hand_over`; ``MSG_DONTWAIT`` alone is not enough on every kernel).
    """
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    ours.setblocking(False)
    theirs.setblocking(False)
    return ours, theirs


def hand_over(channel: socket.socket, sock: socket.socket) -> bool:
    """Send ``sock`` down ``channel`` (a :func:`handoff_channel` end) without waiting; False if full or its reader gone.

    The caller closes its own ``sock`` afterwards either way: once sent,
    the serving process holds the connection.
    """
    try:
        return socket.send_fds(channel, [b"c"], [sock.fileno()], socket.MSG_DONTWAIT | socket.MSG_NOSIGNAL) == 1
    except OSError:  # full (EAGAIN), the reader gone (EPIPE, ECONNREFUSED), or too many in flight
        return False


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
    handed_from: socket.socket | None = None,
    on_tally: Callable[[int, int], None] | None = None,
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
    ``:sender`` of the server's own refusals.

    With ``handed_from`` (this process's end of a :func:`handoff_channel`)
    the server does not listen: it serves the sockets another process
    accepts on ``host:port`` and sends down the channel, each set up as an
    accepted one; ``on_tally(handed, ended)`` is told its counts after
    every change (see :class:`ClamrServer`).
    """
    srv = ClamrServer(max_per_host=max_per_host, name=name,
                      address=(host, port) if handed_from is not None else None)
    setup = _Setup(srv, handler, read_timeout_s, write_timeout_s, max_line_bytes, max_depth, line_deadline_s,
                   ssl, ssl_handshake_timeout_s)
    if handed_from is not None:
        srv.on_tally = on_tally
        srv._handoff = _Handoff(setup, handed_from)
        return srv
    srv.server = await asyncio.get_running_loop().create_server(
        setup.protocol, host, port, ssl=ssl, ssl_handshake_timeout=setup.handshake_timeout)
    return srv


def _host_of(peername: object) -> str:
    return str(peername[0]) if isinstance(peername, tuple) and peername else str(peername)
