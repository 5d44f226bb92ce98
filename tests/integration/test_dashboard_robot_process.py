"""``python -m robot --dashboard``: one robot's console, served by a process beside the capped robot.

Real processes over loopback: the robot (planning on board, so no
workstation is needed) and the dashboard child it starts before its cap.
The page's live stream is read as a browser would (server-sent events);
every wait is on what arrives, never a sleep.
"""

from __future__ import annotations

import json
import subprocess
import sys
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest


@pytest.fixture
def robot_dashboard() -> Iterator[tuple[subprocess.Popen[str], str]]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--map", "forklift", "--serve", "--onboard-fallback", "--idle-exit", "300",
         "--view", "plain", "--realtime", "4", "--dashboard", "127.0.0.1:0", "--dashboard-allow-host", "console.lab"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("dashboard on http://127.0.0.1:"), first + proc.stderr.read()[-2000:]
        assert proc.stdout.readline().startswith("robot listening on 127.0.0.1:")   # it listens, for the page
        yield proc, first.split()[-1]
    finally:
        proc.terminate()
        proc.communicate(timeout=60)


def _origin(url: str) -> str:
    """The page's origin, as the browser sends it with each of the page's POSTs."""
    return url.split("/api/")[0].rstrip("/")


def _post(url: str, body: dict[str, Any]) -> dict[str, Any]:
    request = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                     headers={"Content-Type": "application/json", "Origin": _origin(url)})
    with urllib.request.urlopen(request, timeout=60) as reply:
        return json.loads(reply.read())      # type: ignore[no-any-return]


def _events(url: str) -> Iterator[dict[str, Any]]:
    with urllib.request.urlopen(url + "events", timeout=120) as stream:
        for raw in stream:
            if raw.startswith(b"data: "):
                yield json.loads(raw[6:])


def _address_space_limit(pid: int) -> str:
    for line in Path(f"/proc/{pid}/limits").read_text().splitlines():
        if line.startswith("Max address space"):
            return line.split()[3]
    return "?"


def test_the_robots_dashboard_runs_beside_it_shows_it_live_and_sends_it_tasks(
        robot_dashboard: tuple[subprocess.Popen[str], str]) -> None:
    proc, url = robot_dashboard
    children = [c for c in psutil.Process(proc.pid).children() if "robot.dashboard.robot" in " ".join(c.cmdline())]
    assert len(children) == 1
    if Path(f"/proc/{proc.pid}/limits").exists():
        assert _address_space_limit(proc.pid) != "unlimited"              # the robot is capped ...
        assert _address_space_limit(children[0].pid) == "unlimited"       # ... its web server is not
    with urllib.request.urlopen(url + "api/scene", timeout=60) as reply:
        scene = json.loads(reply.read())
    assert {"node1", "node6", "node11"} <= {n["id"] for n in scene["nodes"]} and scene["robots"] == ["robot1"]
    # Another origin's form is refused (403), before the robot hears of it; --dashboard-allow-host reached the
    # child: the name given is served, another is not.
    form = urllib.request.Request(url + "api/dispatch", method="POST", data=b'{"robot": "robot1", "tasks": '
                                  b'"(unload robot1 block1 node11)"}', headers={"Content-Type": "text/plain",
                                                                                "Origin": "http://127.0.0.1:1"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(form, timeout=60)
    assert refused.value.code == 403 and "own page" in json.loads(refused.value.read())["error"]
    port = url.rstrip("/").rpartition(":")[2]
    with urllib.request.urlopen(urllib.request.Request(url + "api/state", headers={
            "Host": f"console.lab:{port}"}), timeout=60) as reply:
        assert reply.status == 200 and json.loads(reply.read())["tasks"] == []
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(urllib.request.Request(url + "api/state", headers={"Host": "evil.example"}), timeout=60)
    assert refused.value.code == 403

    sent = _post(url + "api/dispatch", {"robot": "robot1", "tasks": "(unload robot1 block1 node11)"})
    task = sent["task"]
    seen_plan, start = False, None
    for snap in _events(url):
        r = snap["robots"].get("robot1")
        if r is None:
            continue
        start = start or (r["x"], r["y"])
        seen_plan = seen_plan or (r["plan"] and r["plan"][0].startswith("(!move robot1"))
        states = {t["id"]: t["state"] for t in snap["tasks"]}
        if states.get(task) == "done":
            break
    assert seen_plan
    assert (r["x"], r["y"]) != start and r["at"] == "node11" and r["done"] == 1
    assert any("UNLOAD" in m or "unload" in m for m in snap["messages"])      # the last CLAMR messages
    beliefs = _post(url + "api/beliefs", {"robot": "robot1"})
    assert "(at robot1 node11)" in beliefs["facts"]


def _refused(url: str, body: dict[str, Any], token: str | None) -> tuple[int, str]:
    headers = {"Content-Type": "application/json"} | ({"Authorization": f"Bearer {token}"} if token else {})
    request = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST", headers=headers)
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=60)
    return refused.value.code, json.loads(refused.value.read())["error"]


def test_with_tokens_an_operator_action_needs_one_and_the_dashboard_authenticates_to_the_robot(
        tmp_path: Path) -> None:
    tokens = tmp_path / "robot1.token"           # the robot's own token only (issue 24)
    tokens.write_text("robot1 robot1-secret\n")
    tokens.chmod(0o600)
    operators = tmp_path / "operators"
    operators.write_text("alice alice-secret   # an operator\n")
    operators.chmod(0o600)
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--map", "forklift", "--serve", "--onboard-fallback", "--idle-exit", "300",
         "--view", "plain", "--realtime", "4", "--token-file", str(tokens), "--dashboard-token-file", str(operators),
         "--dashboard", "127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("dashboard on http://127.0.0.1:"), first + proc.stderr.read()[-2000:]
        url = first.split()[-1]
        task = {"robot": "robot1", "tasks": "(unload robot1 block1 node11)"}
        for path, body in (("api/dispatch", task), ("api/cancel", {"robot": "robot1"}),
                           ("api/beliefs", {"robot": "robot1"})):
            status, reason = _refused(url + path, body, None)
            assert status == 401 and "expected an operator token" in reason
            status, reason = _refused(url + path, body, "alice-secret-but-wrong")
            assert status == 401 and "found another" in reason
        with urllib.request.urlopen(url + "api/state", timeout=60) as reply:    # the views stay open
            assert reply.status == 200 and json.loads(reply.read())["tasks"] == []

        def post(path: str, body: dict[str, Any]) -> dict[str, Any]:
            request = urllib.request.Request(url + path, data=json.dumps(body).encode(), method="POST", headers={
                "Content-Type": "application/json", "Authorization": "Bearer alice-secret"})
            with urllib.request.urlopen(request, timeout=60) as reply:
                return json.loads(reply.read())      # type: ignore[no-any-return]

        next(snap for snap in _events(url) if "robot1" in snap["robots"])      # the robot has said where it is
        # The robot requires tokens on its port: it answers only because the dashboard authenticated.
        beliefs = post("api/beliefs", {"robot": "robot1"})
        assert "(at robot1 node1)" in beliefs["facts"]          # the refused dispatch moved nothing
        sent = post("api/dispatch", task)
        for snap in _events(url):
            if {t["id"]: t["state"] for t in snap["tasks"]}.get(sent["task"]) == "done":
                break
        assert snap["robots"]["robot1"]["at"] == "node11" and snap["robots"]["robot1"]["done"] == 1
        assert "secret" not in json.dumps(snap)             # the open views never show a token
    finally:
        proc.terminate()
        proc.communicate(timeout=60)
