"""The dashboard's web server: a small HTTP/1.1 server on asyncio streams, with server-sent events.

Why not a web framework: the dashboard needs five routes, static files, a
JSON body on three of them and one event stream.  That is a hundred lines
of the standard library (request line, headers, a bounded body, one
response per connection), where a framework would be a dependency that the
robot's plain install and its offline machines must carry.  What it does
not do, it refuses with a status code: no keep-alive (each response closes
its connection, which every browser handles), no chunked request bodies,
nothing larger than :data:`MAX_BODY`.

Routes (``Source`` is what a dashboard shows: :mod:`robot.dashboard.source`):

* ``GET /`` and ``GET /static/<file>``: the page, from package data;
* ``GET /api/scene``: the map (nodes, tracks, shelves, ramp), once;
* ``GET /api/state``: the latest snapshot;
* ``GET /events``: ``text/event-stream``, one ``data:`` line of JSON per
  snapshot, newest first when the browser falls behind;
* ``POST /api/dispatch | /api/cancel | /api/beliefs``: the operator's
  requests, a JSON object in, a JSON object out (400 with ``error`` when the
  source refuses).

Nothing that arrives is evaluated: bodies are JSON, read into plain values
and handed to the source, which checks them.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import Any

from ..errors import DashboardError
from .source import Snapshot, Source, latest_only

__all__ = ["DashboardServer", "MAX_BODY", "parse_dashboard_address", "DEFAULT_ADDRESS"]

#: Where ``--dashboard`` listens when given no address: loopback, a free port.
DEFAULT_ADDRESS = "127.0.0.1:0"

MAX_BODY = 16 * 1024
_MAX_HEADER_LINES = 100
_HEADER_TIMEOUT_S = 10.0
_CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                  ".css": "text/css; charset=utf-8", ".png": "image/png", ".svg": "image/svg+xml"}
_REASONS = {200: "OK", 400: "Bad Request", 404: "Not Found", 405: "Method Not Allowed",
            413: "Payload Too Large", 500: "Internal Server Error"}


def parse_dashboard_address(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` or ``PORT`` (then on loopback); port 0 picks a free one."""
    host, sep, port = text.strip().rpartition(":")
    host = host.strip("[]") if sep else ""
    if not port.isdigit() or not 0 <= int(port) < 65536:
        raise DashboardError(f"expected --dashboard HOST:PORT such as 127.0.0.1:8080 (port 0: any free one), "
                             f"found {text!r}")
    return host or "127.0.0.1", int(port)


class _HttpError(DashboardError):
    """A request the server answers with an error status (and its reason as JSON)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


class DashboardServer:
    """Serves one :class:`Source` on ``host:port`` (port 0: a free one)."""

    def __init__(self, source: Source, host: str = "127.0.0.1", port: int = 0) -> None:
        self.source = source
        self.host, self.port = host, port
        self._server: asyncio.Server | None = None
        self._streams: dict[asyncio.StreamWriter, asyncio.Queue[Snapshot]] = {}
        self._handlers: set[asyncio.Task[Any]] = set()
        self._posts: dict[str, Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]] = {
            "/api/dispatch": source.dispatch, "/api/cancel": source.cancel, "/api/beliefs": source.beliefs,
        }

    async def start(self) -> str:
        """Listen; the page's address, ``http://HOST:PORT/``."""
        try:
            self._server = await asyncio.start_server(self._connection, self.host, self.port)
        except OSError as exc:
            raise DashboardError(f"expected to listen on {self.host}:{self.port}, found {exc.strerror or exc}") from exc
        host, port = self._server.sockets[0].getsockname()[:2]
        self.port = port
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/"

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            for queue in self._streams.values():
                latest_only(queue, {})          # an empty snapshot: the stream's end
            if self._handlers:
                await asyncio.wait(set(self._handlers), timeout=5.0)
            for writer in list(self._streams):
                writer.close()
            await self._server.wait_closed()

    # --- one connection ---------------------------------------------------------------
    async def _connection(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._handlers.add(task)
            task.add_done_callback(self._handlers.discard)
        try:
            method, path, headers = await asyncio.wait_for(_read_head(reader), _HEADER_TIMEOUT_S)
            if method == "GET" and path == "/events":
                await self._events(writer)
                return
            status, kind, body = await self._answer(method, path, headers, reader)
        except _HttpError as exc:
            status, kind, body = exc.status, "application/json", _json({"error": str(exc)})
        except (TimeoutError, ConnectionError, asyncio.IncompleteReadError):
            writer.close()
            return
        with contextlib.suppress(ConnectionError):
            writer.write(_head(status, kind, len(body)) + body)
            await writer.drain()
        writer.close()

    async def _answer(self, method: str, path: str, headers: dict[str, str],
                      reader: asyncio.StreamReader) -> tuple[int, str, bytes]:
        path = path.split("?", 1)[0]
        if path in self._posts:
            if method != "POST":
                raise _HttpError(405, f"expected POST for {path}, found {method}")
            request = await _read_json(reader, headers)
            try:
                reply = await self._posts[path](request)
            except DashboardError as exc:
                raise _HttpError(400, str(exc)) from exc
            return 200, "application/json", _json(reply)
        if method != "GET":
            raise _HttpError(405, f"expected GET for {path}, found {method}")
        if path == "/api/scene":
            return 200, "application/json", _json(self.source.scene())
        if path == "/api/state":
            return 200, "application/json", _json(self.source.snapshot())
        name = "index.html" if path == "/" else path.removeprefix("/static/") if path.startswith("/static/") else ""
        return _static(name)

    async def _events(self, writer: asyncio.StreamWriter) -> None:
        """One snapshot per ``data:`` event until the browser goes; the first is the latest now."""
        queue = self.source.subscribe()
        self._streams[writer] = queue
        try:
            writer.write(b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n"
                         b"Connection: close\r\n\r\nretry: 1000\n\n")
            snap = self.source.snapshot()
            while True:
                writer.write(b"data: " + _json(snap) + b"\n\n")
                await writer.drain()
                snap = await queue.get()
                if not snap:                    # the server is closing
                    break
        except (ConnectionError, RuntimeError):
            pass
        finally:
            self.source.unsubscribe(queue)
            self._streams.pop(writer, None)
            writer.close()


async def _read_head(reader: asyncio.StreamReader) -> tuple[str, str, dict[str, str]]:
    line = (await reader.readline()).decode("latin-1").strip()
    parts = line.split()
    if len(parts) != 3 or not parts[2].startswith("HTTP/"):
        raise _HttpError(400, f"expected a request line such as 'GET / HTTP/1.1', found {line[:80]!r}")
    headers: dict[str, str] = {}
    for _ in range(_MAX_HEADER_LINES):
        raw = (await reader.readline()).decode("latin-1")
        if raw in ("\r\n", "\n", ""):
            return parts[0].upper(), parts[1], headers
        name, sep, value = raw.partition(":")
        if not sep:
            raise _HttpError(400, f"expected a header 'Name: value', found {raw.strip()[:80]!r}")
        headers[name.strip().lower()] = value.strip()
    raise _HttpError(400, f"expected at most {_MAX_HEADER_LINES} header lines, found more")


async def _read_json(reader: asyncio.StreamReader, headers: dict[str, str]) -> dict[str, Any]:
    if "chunked" in headers.get("transfer-encoding", "").lower():
        raise _HttpError(400, "expected a Content-Length body, found a chunked one")
    try:
        length = int(headers.get("content-length", "0"))
    except ValueError:
        raise _HttpError(400, f"expected a whole Content-Length, found {headers['content-length'][:20]!r}") from None
    if length > MAX_BODY:
        raise _HttpError(413, f"expected a body of at most {MAX_BODY} bytes, found {length}")
    body = await reader.readexactly(length) if length > 0 else b""
    try:
        value = json.loads(body.decode("utf-8") or "{}")
    except (UnicodeDecodeError, ValueError) as exc:
        raise _HttpError(400, f"expected a JSON object, found something else ({exc})") from None
    if not isinstance(value, dict):
        raise _HttpError(400, f"expected a JSON object, found {type(value).__name__}")
    return value


def _static(name: str) -> tuple[int, str, bytes]:
    suffix = name[name.rfind("."):] if "." in name else ""
    if not name or "/" in name or name.startswith(".") or suffix not in _CONTENT_TYPES:
        raise _HttpError(404, f"expected /, /api/... or /static/<file>, found no such page {name!r}")
    try:
        body = resources.files("robot.dashboard").joinpath("static", name).read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise _HttpError(404, f"expected a file of the dashboard, found no {name!r}") from None
    return 200, _CONTENT_TYPES[suffix], body


def _head(status: int, kind: str, length: int) -> bytes:
    return (f"HTTP/1.1 {status} {_REASONS.get(status, 'Error')}\r\nContent-Type: {kind}\r\n"
            f"Content-Length: {length}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n").encode("latin-1")


def _json(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode("utf-8")
