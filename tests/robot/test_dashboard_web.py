"""The dashboard's web server over real loopback sockets, on a real coordinator and hub (no robots connected).

Bad input gets a status code and a sentence, never a dropped connection or
a traceback; the page's files come from package data.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import aiohttp
import pytest

import warehouse_maps as wm
from robot.cpl.fleet_layout import FleetLayout
from robot.dashboard.tokens import OperatorTokens
from robot.dashboard.web import MAX_BODY, DashboardServer, parse_dashboard_address
from robot.errors import DashboardError
from robot.fleet.coordinator import Coordinator
from robot.fleet.dashboard import FleetSource
from robot.fleet.hub import FleetHub

WAREHOUSE = wm.load_map("warehouse")


async def _exchange(port: int, raw: bytes, as_page: bool = True) -> tuple[int, dict[str, str], bytes]:
    """One raw request; ``as_page``: with the headers the dashboard's own page would send when ``raw`` has none."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    line, sep, rest = raw.partition(b"\r\n")
    added = b""
    if as_page:
        head = raw.partition(b"\r\n\r\n")[0].lower()
        added += b"" if b"\r\nhost:" in head else f"Host: 127.0.0.1:{port}\r\n".encode()
        if raw.startswith(b"POST "):      # a browser's POST from the page: its origin, and JSON
            added += b"" if b"\r\norigin:" in head else f"Origin: http://127.0.0.1:{port}\r\n".encode()
            added += b"" if b"\r\ncontent-type:" in head else b"Content-Type: application/json\r\n"
    writer.write(line + sep + added + b"Connection: close\r\n" + rest if sep else raw)    # one response, then closed
    await writer.drain()
    data = await reader.read()
    writer.close()
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = {k.lower(): v.strip() for k, _, v in (line.partition(":") for line in lines[1:])}
    return int(lines[0].split()[1]), headers, body


def _post(path: str, body: bytes) -> bytes:
    return f"POST {path} HTTP/1.1\r\nContent-Length: {len(body)}\r\n\r\n".encode() + body


async def served(operators: OperatorTokens | None = None, allow_hosts: tuple[str, ...] = ()) -> AsyncIterator[int]:
    """A dashboard on a free port over a coordinator no robot has joined; yields the port once."""
    coordinator = Coordinator(FleetLayout.of(WAREHOUSE, 2))
    hub = FleetHub(coordinator.snapshot, lambda: [])
    server = DashboardServer(FleetSource(hub, coordinator, WAREHOUSE), "127.0.0.1", 0, operators=operators,
                             allow_hosts=allow_hosts)
    url = await server.start()
    assert url == f"http://127.0.0.1:{server.port}/"
    try:
        yield server.port
    finally:
        await server.close()


def run(coro: Any) -> Any:
    return asyncio.run(coro)


def test_the_page_and_its_files_come_from_package_data() -> None:
    async def go() -> None:
        async for port in served():
            status, headers, body = await _exchange(port, b"GET / HTTP/1.1\r\n\r\n")
            assert status == 200 and headers["content-type"].startswith("text/html") and b"/static/app.js" in body
            status, headers, body = await _exchange(port, b"GET /static/app.js HTTP/1.1\r\n\r\n")
            assert status == 200 and b"EventSource" in body and int(headers["content-length"]) == len(body)
            for bad in (b"/static/../web.py", b"/static/nothing.js", b"/elsewhere"):
                status, _, body = await _exchange(port, b"GET " + bad + b" HTTP/1.1\r\n\r\n")
                assert status == 404 and b"error" in body

    run(go())


def test_the_scene_and_the_state_are_json() -> None:
    async def go() -> None:
        async for port in served():
            status, _, body = await _exchange(port, b"GET /api/scene HTTP/1.1\r\n\r\n")
            scene = json.loads(body)
            assert status == 200 and len(scene["nodes"]) == 28 and len(scene["tracks"]) == 33
            assert {o["kind"] for o in scene["obstacles"]} == {"shelf", "ramp", "wall"}
            assert scene["robots"] == ["robot1", "robot2"]
            status, _, body = await _exchange(port, b"GET /api/state HTTP/1.1\r\n\r\n")
            state = json.loads(body)
            assert status == 200 and set(state["robots"]) == {"robot1", "robot2"}
            assert state["reserved"] == {"robot1": ["n00"], "robot2": ["n60"]}      # each holds its home

    run(go())


def test_the_event_stream_starts_with_the_latest_snapshot() -> None:
    async def go() -> None:
        async for port in served():
            async with aiohttp.ClientSession() as session, session.get(f"http://127.0.0.1:{port}/events") as reply:
                assert reply.headers["content-type"] == "text/event-stream"
                assert await reply.content.readline() == b"retry: 1000\n"
                assert await reply.content.readline() == b"\n"
                event = await reply.content.readline()
                assert event.startswith(b"data: ") and "robots" in json.loads(event[6:])

    run(go())


@pytest.mark.parametrize(("raw", "status", "words"), [
    (_post("/api/dispatch", b"[1, 2]"), 400, "expected a JSON object, found list"),
    (_post("/api/dispatch", b"{not json"), 400, "expected a JSON object"),
    (_post("/api/dispatch", b'{"robot": "robot1"}'), 400, "expected tasks, one per line"),
    (_post("/api/dispatch", b'{"robot": "robot1", "tasks": "(fly robot1 n03)"}'), 400,
     "expected a task of the fleet domain"),
    (_post("/api/dispatch", b'{"robot": "robot1", "tasks": "(goto robot2 n03)"}'), 400, "expected a task for robot1"),
    (_post("/api/dispatch", b'{"robot": "robot1", "tasks": "(goto robot1 n03)"}'), 400,
     "expected robot1 to be connected, found it not connected"),
    (_post("/api/cancel", b'{"robot": "robot9"}'), 400, "expected a robot of the fleet (robot1, robot2)"),
    (_post("/api/cancel", b'{"robot": "robot1", "id": "t3) (x"}'), 400, "expected a job or task id"),
    (_post("/api/beliefs", b'{"robot": "../x"}'), 400, "expected a robot such as robot1"),
    (b"GET /api/dispatch HTTP/1.1\r\n\r\n", 405, "expected POST"),
    (f"POST /api/cancel HTTP/1.1\r\nContent-Length: {MAX_BODY + 1}\r\n\r\n".encode(), 413, "at most"),
])
def test_bad_requests_get_a_status_and_a_reason(raw: bytes, status: int, words: str) -> None:
    async def go() -> None:
        async for port in served():
            got, headers, body = await _exchange(port, raw)
            assert got == status, body
            assert headers["content-type"].startswith("application/json")
            assert words in json.loads(body)["error"]

    run(go())


def test_a_request_line_that_is_not_http_gets_400_and_a_reason_not_a_dropped_connection() -> None:
    async def go() -> None:
        async for port in served():
            got, _, body = await _exchange(port, b"NONSENSE\r\n\r\n")
            assert got == 400 and b"Invalid method" in body       # aiohttp's parser's words, then closed

    run(go())


def test_one_connection_carries_several_requests_and_close_ends_open_event_streams() -> None:
    async def go() -> None:
        coordinator = Coordinator(FleetLayout.of(WAREHOUSE, 2))
        server = DashboardServer(FleetSource(FleetHub(coordinator.snapshot, lambda: []), coordinator, WAREHOUSE))
        url = await server.start()
        connector = aiohttp.TCPConnector(limit=1)
        async with aiohttp.ClientSession(connector=connector) as session:
            for path in ("api/state", "api/scene", "api/state"):     # keep-alive: one socket for all three
                async with session.get(url + path) as reply:
                    assert reply.status == 200 and reply.headers.get("connection", "").lower() != "close"
            async with session.get(url + "events") as stream:
                await stream.content.readline()
                closing = asyncio.ensure_future(server.close())
                rest = await asyncio.wait_for(stream.content.read(), 30)    # the stream ends: EOF
                await asyncio.wait_for(closing, 30)
                assert stream.content.at_eof() and rest.count(b"data: ") <= 2
        async with aiohttp.ClientSession() as session:
            with pytest.raises(aiohttp.ClientConnectionError):
                await session.get(url + "api/state")

    run(go())


def _operators(tmp_path: Path) -> OperatorTokens:
    path = tmp_path / "operators"
    path.write_text("# who may act\nalice a-Secret-1\nbob b-Secret-2\n")
    return OperatorTokens.load(path)


@pytest.mark.parametrize(("authorization", "words"), [
    (None, "expected an operator token (Authorization: Bearer TOKEN"),
    ("Basic YWxpY2U6eA==", "expected an operator token"),
    ("Bearer ", "expected an operator token"),
    ("Bearer a-Secret-", "expected an operator token of operators, found another"),
    ("Bearer robot1", "found another"),
])
def test_with_operator_tokens_an_action_without_the_right_one_gets_401_before_the_source_hears(
        tmp_path: Path, authorization: str | None, words: str) -> None:
    body = b'{"robot": "robot1", "tasks": "(goto robot1 n03)"}'
    auth = f"Authorization: {authorization}\r\n".encode() if authorization else b""

    async def go() -> None:
        async for port in served(_operators(tmp_path)):
            for path in ("/api/dispatch", "/api/cancel", "/api/beliefs"):
                raw = f"POST {path} HTTP/1.1\r\nContent-Length: {len(body)}\r\n".encode() + auth
                got, headers, reply = await _exchange(port, raw + b"\r\n" + body)
                assert got == 401 and headers["www-authenticate"].startswith("Bearer")
                assert words in json.loads(reply)["error"]
            for path in ("/", "/api/scene", "/api/state"):                  # the views stay open
                got, _, _ = await _exchange(port, f"GET {path} HTTP/1.1\r\n\r\n".encode())
                assert got == 200

    run(go())


def test_with_the_right_operator_token_the_action_reaches_the_source(tmp_path: Path) -> None:
    body = b'{"robot": "robot1", "tasks": "(goto robot1 n03)"}'

    async def go() -> None:
        async for port in served(_operators(tmp_path)):
            for token in ("a-Secret-1", "b-Secret-2"):
                raw = (f"POST /api/dispatch HTTP/1.1\r\nContent-Length: {len(body)}\r\n"
                       f"Authorization: Bearer {token}\r\n\r\n").encode() + body
                got, _, reply = await _exchange(port, raw)
                # the coordinator's own answer: no robot has joined this fleet
                assert got == 400 and "expected robot1 to be connected" in json.loads(reply)["error"]

    run(go())


@pytest.mark.parametrize(("text", "words"), [
    ("", "expected at least one 'NAME TOKEN' line"),
    ("alice\n", "expected 'ROBOT-ID TOKEN'"),
    ("alice x\nalice y\n", "expected each robot once"),
])
def test_an_operators_file_that_cannot_be_used_is_refused_in_words(tmp_path: Path, text: str, words: str) -> None:
    path = tmp_path / "operators"
    path.write_text(text)
    with pytest.raises(DashboardError, match=words):
        OperatorTokens.load(path)
    with pytest.raises(DashboardError, match="expected a readable tokens file"):
        OperatorTokens.load(tmp_path / "missing")


@pytest.mark.parametrize(("text", "address"), [
    ("127.0.0.1:0", ("127.0.0.1", 0)), ("8080", ("127.0.0.1", 8080)), (":0", ("127.0.0.1", 0)),
    ("0.0.0.0:9000", ("0.0.0.0", 9000)), ("[::1]:0", ("::1", 0)),
])
def test_dashboard_addresses_default_to_loopback(text: str, address: tuple[str, int]) -> None:
    assert parse_dashboard_address(text) == address


@pytest.mark.parametrize("text", ["host:", "host:99999", "localhost:http", ""])
def test_bad_dashboard_addresses_are_refused_in_words(text: str) -> None:
    with pytest.raises(DashboardError, match="expected --dashboard HOST:PORT"):
        parse_dashboard_address(text)
