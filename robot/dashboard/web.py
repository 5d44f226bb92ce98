"""The dashboard's web server: :mod:`aiohttp.web`, with server-sent events.

Why aiohttp: HTTP parsing (request lines, headers, chunked bodies, bad
input of every kind), keep-alive, streaming responses and size limits are
the part of a web server where hand-written code goes wrong quietly; a
well-kept asyncio library does them, and this module keeps only what is
the dashboard's own: five routes, a JSON body bounded by :data:`MAX_BODY`,
one event stream, the operator's token, and errors as JSON sentences.

Routes (``Source`` is what a dashboard shows: :mod:`robot.dashboard.source`):

* ``GET /`` and ``GET /static/<file>``: the page, from package data;
* ``GET /api/scene``: the map (nodes, tracks, shelves, ramp), once;
* ``GET /api/state``: the latest snapshot;
* ``GET /events``: ``text/event-stream``, one ``data:`` line of JSON per
  snapshot, newest first when the browser falls behind;
* ``POST /api/dispatch | /api/cancel | /api/beliefs``: the operator's
  requests, a JSON object in, a JSON object out (400 with ``error`` when the
  source refuses).  With operator tokens (:class:`OperatorTokens`), these
  need ``Authorization: Bearer TOKEN`` and are answered 401 without it,
  before the source (and so any robot) hears of them; the read-only routes
  stay open (docs/security.md says why).

Other origins are refused (:mod:`robot.dashboard.guard`): every route
needs a ``Host`` the dashboard serves (DNS rebinding), and the operator's
requests need this page's ``Origin`` (or, without one, an operator token)
and ``Content-Type: application/json``; each refusal is a 403 with its
reason, checked before the token, the body or the source.  A body nested
deeper than :data:`~robot.dashboard.guard.MAX_JSON_DEPTH` is a 400.

Nothing that arrives is evaluated: bodies are JSON, read into plain values
and handed to the source, which checks them.
"""

from __future__ import annotations

import asyncio
import json
import secrets
from collections.abc import Awaitable, Callable, Iterable
from importlib import resources
from typing import Any

from aiohttp import web

from ..errors import DashboardError
from .guard import MAX_JSON_DEPTH, HostNames, content_type_refusal, json_depth_exceeds, origin_refusal
from .source import Snapshot, Source, latest_only
from .tokens import OperatorTokens

__all__ = ["DashboardServer", "MAX_BODY", "parse_dashboard_address", "DEFAULT_ADDRESS"]

#: Where ``--dashboard`` listens when given no address: loopback, a free port.
DEFAULT_ADDRESS = "127.0.0.1:0"

MAX_BODY = 16 * 1024
_SHUTDOWN_S = 5.0
#: How long a refused request's unread body is drained before its connection closes (aiohttp's default: 10 s).
_LINGER_S = 1.0
_CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                  ".css": "text/css; charset=utf-8", ".png": "image/png", ".svg": "image/svg+xml"}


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


def _json(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode("utf-8")


def _reply(status: int, value: Any, **headers: str) -> web.Response:
    return web.Response(status=status, body=_json(value), content_type="application/json",
                        headers={"Cache-Control": "no-store", **headers})


@web.middleware
async def _errors_as_json(request: web.Request,
                          handler: Callable[[web.Request], Awaitable[web.StreamResponse]]) -> web.StreamResponse:
    """Every refusal is a status and a sentence in JSON, whether ours or aiohttp's (404, 405, 413)."""
    try:
        return await handler(request)
    except _HttpError as exc:
        extra = {"WWW-Authenticate": 'Bearer realm="dashboard"'} if exc.status == 401 else {}
        return _reply(exc.status, {"error": str(exc)}, **extra)
    except web.HTTPException as exc:
        if exc.status < 400:
            raise
        return _reply(exc.status, {"error": f"expected a page of the dashboard, found {request.method} "
                                            f"{request.path[:80]!r} refused: {exc.reason}"})


class DashboardServer:
    """Serves one :class:`Source` on ``host:port`` (port 0: a free one).

    With ``operators`` (tokens), the operator's requests need one of them.
    ``allow_hosts``: names besides its own that a ``Host`` header may give
    (a proxy's, a DNS name of this machine: ``--dashboard-allow-host``).
    """

    def __init__(self, source: Source, host: str = "127.0.0.1", port: int = 0,
                 operators: OperatorTokens | None = None, allow_hosts: Iterable[str] = ()) -> None:
        self.source = source
        self.host, self.port = host, port
        self.operators = operators
        self.hosts = HostNames(host, allow_hosts)
        self._runner: web.AppRunner | None = None
        self.instance = secrets.token_hex(8)
        self._streams: set[asyncio.Queue[Snapshot]] = set()
        self._posts: dict[str, Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]] = {
            "/api/dispatch": source.dispatch, "/api/cancel": source.cancel, "/api/beliefs": source.beliefs,
        }

    def _app(self) -> web.Application:
        app = web.Application(client_max_size=MAX_BODY, middlewares=[_errors_as_json, self._own_host])
        for path in self._posts:
            app.router.add_route("*", path, self._operator)
        app.router.add_get("/api/scene", self._scene)
        app.router.add_get("/api/state", self._state)
        app.router.add_get("/events", self._events)
        app.router.add_get("/", self._static)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_route("*", "/{tail:.*}", self._elsewhere)
        return app

    async def start(self) -> str:
        """Listen; the page's address, ``http://HOST:PORT/``."""
        runner = web.AppRunner(self._app(), access_log=None, handle_signals=False,
                               shutdown_timeout=_SHUTDOWN_S, lingering_time=_LINGER_S)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        try:
            await site.start()
        except OSError as exc:
            await runner.cleanup()
            raise DashboardError(f"expected to listen on {self.host}:{self.port}, found {exc.strerror or exc}") from exc
        self._runner = runner
        host, port = runner.addresses[0][:2]      # the bound address (port 0: the one picked)
        self.port = port
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/"

    async def close(self) -> None:
        """Stop listening; open event streams end (an empty snapshot), then the runner waits for its handlers."""
        if self._runner is not None:
            runner, self._runner = self._runner, None
            for queue in self._streams:
                latest_only(queue, {})
            await runner.cleanup()

    @web.middleware
    async def _own_host(self, request: web.Request,
                        handler: Callable[[web.Request], Awaitable[web.StreamResponse]]) -> web.StreamResponse:
        """Every route, the views too: a page that reached us by DNS rebinding reads nothing."""
        refused = self.hosts.refusal(request.headers.get("Host"))
        if refused is not None:
            raise _HttpError(403, refused)
        return await handler(request)

    # --- the routes ------------------------------------------------------------------------
    async def _scene(self, _: web.Request) -> web.Response:
        # "instance": which server this is; a page that reconnects to another (a restart) reloads its scene.
        return _reply(200, {**self.source.scene(), "instance": self.instance})

    async def _state(self, _: web.Request) -> web.Response:
        return _reply(200, self.source.snapshot())

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info.get("name", "index.html")
        suffix = name[name.rfind("."):] if "." in name else ""
        if not name or "/" in name or name.startswith(".") or suffix not in _CONTENT_TYPES:
            raise _HttpError(404, f"expected /, /api/... or /static/<file>, found no such page {name!r}")
        try:
            body = resources.files("robot.dashboard").joinpath("static", name).read_bytes()
        except (FileNotFoundError, IsADirectoryError):
            raise _HttpError(404, f"expected a file of the dashboard, found no {name!r}") from None
        return web.Response(body=body, headers={"Content-Type": _CONTENT_TYPES[suffix], "Cache-Control": "no-store"})

    async def _elsewhere(self, request: web.Request) -> web.Response:
        if request.method != "GET":
            raise _HttpError(405, f"expected GET for {request.path[:80]}, found {request.method}")
        raise _HttpError(404, f"expected /, /api/... or /static/<file>, found no such page {request.path[:80]!r}")

    async def _operator(self, request: web.Request) -> web.Response:
        if request.method != "POST":
            raise _HttpError(405, f"expected POST for {request.path}, found {request.method}")
        refused = origin_refusal(request.headers.get("Origin"), request.headers.get("Host", ""),
                                 tokens=self.operators is not None)
        if refused is not None:
            raise _HttpError(403, refused)
        if self.operators is not None:
            refused = self.operators.refusal(request.headers.get("Authorization"))
            if refused is not None:
                raise _HttpError(401, refused)
        refused = content_type_refusal(request.headers.get("Content-Type"))
        if refused is not None:
            raise _HttpError(403, refused)
        body = await _read_json(request)
        try:
            reply = await self._posts[request.path](body)
        except DashboardError as exc:
            raise _HttpError(400, str(exc)) from exc
        return _reply(200, reply)

    async def _events(self, request: web.Request) -> web.StreamResponse:
        """One snapshot per ``data:`` event until the browser goes or the server closes; the first is the latest."""
        queue = self.source.subscribe()
        self._streams.add(queue)
        response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-store"})
        try:
            await response.prepare(request)
            await response.write(b"retry: 1000\n\n")
            snap = self.source.snapshot()
            while snap:                           # an empty snapshot: the server is closing
                await response.write(b"data: " + _json(snap) + b"\n\n")
                snap = await queue.get()
        except (ConnectionError, RuntimeError):
            pass                                  # the browser went
        finally:
            self.source.unsubscribe(queue)
            self._streams.discard(queue)
        return response


async def _read_json(request: web.Request) -> dict[str, Any]:
    length = request.content_length
    if length is not None and length > MAX_BODY:
        raise _HttpError(413, f"expected a body of at most {MAX_BODY} bytes, found {length}")
    try:
        raw = await request.read()
    except web.HTTPRequestEntityTooLarge:
        raise _HttpError(413, f"expected a body of at most {MAX_BODY} bytes, found more") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _HttpError(400, f"expected a JSON object in UTF-8, found something else ({exc})") from None
    if json_depth_exceeds(text):
        raise _HttpError(400, f"expected a JSON object nested at most {MAX_JSON_DEPTH} deep, found deeper")
    try:
        value = json.loads(text or "{}")
    except (ValueError, RecursionError) as exc:
        raise _HttpError(400, f"expected a JSON object, found something else ({exc})") from None
    if not isinstance(value, dict):
        raise _HttpError(400, f"expected a JSON object, found {type(value).__name__}")
    return value
