"""Requests from other origins, over a real loopback socket: the dashboard obeys its own page only.

A real :class:`~robot.dashboard.web.DashboardServer` over a real
coordinator (no robot joined); each request is written raw, byte for byte,
so every header is the test's own choice.  A request the guard lets through
reaches the source, which answers ``400 expected robot1 to be connected``:
that answer is the proof that the guard, not the source, refused the
others.  The rows of docs/security.md's hostile-input table that name this
file are checked against its tests at the end.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from test_dashboard_web import _exchange, _operators, run, served

from robot.dashboard.guard import MAX_JSON_DEPTH, HostNames, split_host

ROOT = Path(__file__).resolve().parents[2]
DISPATCH = b'{"robot": "robot1", "tasks": "(goto robot1 n03)"}'
#: What the source itself answers a dispatch that got past the guard (no robot has joined the fleet).
REACHED = "expected robot1 to be connected"
PATHS = ("/api/dispatch", "/api/cancel", "/api/beliefs")


def _request(method: str, path: str, headers: dict[str, str], body: bytes = b"") -> bytes:
    lines = [f"{method} {path} HTTP/1.1", *(f"{k}: {v}" for k, v in headers.items())]
    if method != "POST":
        body = b""
    lines.append(f"Content-Length: {len(body)}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


def _page(port: int, **extra: str) -> dict[str, str]:
    """The headers the dashboard's own page sends with a POST (Chromium's, less the ones nobody reads)."""
    return {"Host": f"127.0.0.1:{port}", "Origin": f"http://127.0.0.1:{port}",
            "Content-Type": "application/json", **extra}


async def _send(port: int, raw: bytes) -> tuple[int, str]:
    status, headers, body = await _exchange(port, raw, as_page=False)
    assert headers["content-type"].startswith("application/json"), body
    return status, json.loads(body)["error"]


def _reached(got: tuple[int, str]) -> bool:
    return got[0] == 400 and REACHED in got[1]


def test_a_request_as_the_page_sends_it_reaches_the_source() -> None:
    """The control: with the page's own headers the source answers, so the refusals below are the guard's."""
    async def go() -> None:
        async for port in served():
            for headers in (_page(port), _page(port, **{"Content-Type": "application/json; charset=utf-8"}),
                            _page(port, Host=f"localhost:{port}", Origin=f"http://localhost:{port}")):
                got = await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH))
                assert _reached(got), headers

    run(go())


@pytest.mark.parametrize("content_type", [
    "text/plain", "text/plain;charset=UTF-8", "application/x-www-form-urlencoded",
    "multipart/form-data; boundary=x", None,
])
def test_form_post_a_body_that_is_not_declared_json_is_403(content_type: str | None) -> None:
    """What a page of any origin may send without asking (a form); the body itself is valid JSON."""
    async def go() -> None:
        async for port in served():
            for path in PATHS:
                headers = _page(port)
                if content_type is None:
                    del headers["Content-Type"]
                else:
                    headers["Content-Type"] = content_type
                status, reason = await _send(port, _request("POST", path, headers, DISPATCH))
                assert status == 403 and "expected Content-Type: application/json" in reason, reason

    run(go())


@pytest.mark.parametrize("origin", [
    "http://127.0.0.1:1", "http://evil.example", "null", "https://127.0.0.1", "http://127.0.0.1",
    "http://localhost:{port}", "ftp://127.0.0.1:{port}", "http://127.0.0.1:{port}/path", "http://[::1",
    "http://127.0.0.1:{port}@evil.example", "",
])
def test_cross_origin_an_operators_request_from_another_origin_is_403(origin: str) -> None:
    async def go() -> None:
        async for port in served():
            for path in PATHS:
                headers = _page(port, Origin=origin.format(port=port))
                status, reason = await _send(port, _request("POST", path, headers, DISPATCH))
                assert status == 403 and "expected a request from this dashboard's own page" in reason, reason

    run(go())


def test_no_origin_without_operator_tokens_is_403_and_with_them_the_token_decides(tmp_path: Path) -> None:
    async def go() -> None:
        async for port in served():
            headers = _page(port)
            del headers["Origin"]
            status, reason = await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH))
            assert status == 403 and "expected an Origin header" in reason and "operator token" in reason
        async for port in served(_operators(tmp_path)):
            headers = _page(port)
            del headers["Origin"]
            status, reason = await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH))
            assert status == 401 and "expected an operator token" in reason
            headers["Authorization"] = "Bearer a-Secret-1"
            assert _reached(await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH)))
            # A token does not make another origin's page welcome.
            headers["Origin"] = "http://evil.example"
            status, reason = await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH))
            assert status == 403 and "own page" in reason

    run(go())


@pytest.mark.parametrize("host", ["evil.example:{port}", "evil.example", "127.0.0.1.nip.io:{port}", "", "a:b:c",
                                  "[::1", "127.0.0.2:{port}"])
def test_dns_rebinding_a_host_the_dashboard_does_not_serve_is_403_on_every_route(host: str) -> None:
    async def go() -> None:
        async for port in served():
            name = host.format(port=port)
            for method, path in (("GET", "/"), ("GET", "/api/state"), ("GET", "/events"), ("POST", "/api/dispatch")):
                headers = {"Host": name, "Origin": f"http://{name}", "Content-Type": "application/json"}
                status, reason = await _send(port, _request(method, path, headers, DISPATCH))
                assert status == 403 and "expected a Host" in reason, (path, reason)
                assert "state" not in reason and "robot1" not in reason      # nothing of the fleet in the answer

    run(go())


def test_a_request_without_any_host_header_is_403() -> None:
    async def go() -> None:
        async for port in served():
            status, reason = await _send(port, b"GET /api/state HTTP/1.0\r\n\r\n")
            assert status == 403 and "expected a Host header naming this dashboard, found none" in reason

    run(go())


def test_an_allowed_host_is_served_and_its_own_origin_obeyed() -> None:
    async def go() -> None:
        async for port in served(allow_hosts=("Console.Lab",)):
            name = f"console.lab:{port}"
            status, _, body = await _exchange(port, f"GET /api/state HTTP/1.1\r\nHost: {name}\r\n\r\n".encode())
            assert status == 200 and "robot1" in json.loads(body)["robots"]
            headers = {"Host": name, "Origin": f"http://{name}", "Content-Type": "application/json"}
            assert _reached(await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH)))
            headers["Origin"] = f"http://127.0.0.1:{port}"          # served, but not this page's origin
            assert (await _send(port, _request("POST", "/api/dispatch", headers, DISPATCH)))[0] == 403
            status, reason = await _send(port, _request("GET", "/", {"Host": f"other.lab:{port}"}))
            assert status == 403 and "console.lab" in reason and "--dashboard-allow-host" in reason

    run(go())


def _nested(depth: int) -> bytes:
    return b'{"robot": "robot1", "x": ' + b"[" * (depth - 1) + b"]" * (depth - 1) + b"}"


@pytest.mark.parametrize(("body", "words"), [
    (b"[" * 8000 + b"]" * 8000, f"nested at most {MAX_JSON_DEPTH} deep"),
    (b"{" * 8000, f"nested at most {MAX_JSON_DEPTH} deep"),
    (_nested(MAX_JSON_DEPTH + 1), "nested at most"),
    (b'{"robot": "robot1", "tasks": "(goto', "expected a JSON object"),
    (b'{"robot": "robot1"} trailing', "expected a JSON object"),
    (b'{"robot": "\xff"}', "expected a JSON object in UTF-8"),
    (b"[" * 5 + b"]" * 5, "expected a JSON object, found list"),
])
def test_deep_json_malformed_or_too_deep_json_is_400_and_the_server_goes_on(body: bytes, words: str) -> None:
    async def go() -> None:
        async for port in served():
            for path in PATHS:
                status, reason = await _send(port, _request("POST", path, _page(port), body))
                assert status == 400 and words in reason, reason
            assert _reached(await _send(port, _request("POST", "/api/dispatch", _page(port), DISPATCH)))

    run(go())


def test_json_as_deep_as_allowed_and_brackets_inside_strings_reach_the_source() -> None:
    async def go() -> None:
        async for port in served():
            status, reason = await _send(port, _request("POST", "/api/dispatch", _page(port), _nested(MAX_JSON_DEPTH)))
            assert status == 400 and "expected tasks, one per line" in reason       # the source's own answer
            brackets = json.dumps({"robot": "robot1", "tasks": "[{" * 3000}).encode()
            status, reason = await _send(port, _request("POST", "/api/dispatch", _page(port), brackets))
            assert status == 400 and "nested" not in reason                        # the task parser's refusal

    run(go())


def test_every_address_serves_ip_literals_and_localhost_but_no_other_name() -> None:
    """Listening on every address, any IP is a name it serves: DNS rebinding needs a name, never an IP."""
    names = HostNames("0.0.0.0", ["console.lab"])
    assert all(names.refusal(h) is None for h in ("192.0.2.7:8080", "[2001:db8::1]:80", "localhost", "console.lab"))
    assert names.refusal("evil.example:8080") is not None
    loopback = HostNames("127.0.0.1")
    assert loopback.refusal("192.0.2.7:8080") is not None and loopback.refusal("LOCALHOST.:8080") is None
    assert split_host("[::1]:8080") == ("::1", 8080) and split_host("::1") is None and split_host("a:99999") is None


# ------------------------------------------------------------------ the rows of docs/security.md


def test_the_security_table_rows_naming_this_file_name_its_tests() -> None:
    text = (ROOT / "docs" / "security.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `(dashboard-[a-z-]+)` \|.*`tests/robot/test_dashboard_origin\.py::(test_\w+)`",
                      text, flags=re.MULTILINE)
    assert {row for row, _ in rows} == {"dashboard-form-post", "dashboard-cross-origin", "dashboard-no-origin",
                                        "dashboard-dns-rebinding", "dashboard-deep-json"}
    for row, test in rows:
        assert test in globals() and row.removeprefix("dashboard-").replace("-", "_") in test, (row, test)
