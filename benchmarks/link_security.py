"""What each protection of the CLAMR link costs, on loopback: TLS handshake, token check, TLS records.

Two figures per setup, each a median over repeats, side by side in one run:

- **connect**: open a connection (TCP, plus the TLS handshake), AUTHENTICATE
  when tokens are on, and get one plan: what a robot pays once per link;
- **request**: one REQUEST PLAN on an open connection (ACK-LEDGE and INFORM
  PLAN): what every further request pays.

Setups: plain TCP (the paper's), TLS, TLS with a token, mutual TLS with a
token. Ratios are against plain TCP. Certificates are made with ``openssl``
in a temporary folder. Each setup has its own in-process workstation with
the embedded planner planning in the server (no worker round trip to blur
the figures), all running at once, and the setups take turns, so a busy
spell of a shared machine hits them alike; the answer cache is off so that
each request is planned.

    python benchmarks/link_security.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.util
import ssl
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from types import ModuleType

import clamr
from clamr.aio import ClamrClient
from clamr.aio.auth import authenticate
from clamr.aio.tls import client_context
from workstation import WorkstationConfig, running_workstation

ROOT = Path(__file__).resolve().parents[1]


def _tls_certs() -> ModuleType:
    """The tests' certificate maker (tests/ is not a package, and its folders would shadow ours on sys.path)."""
    spec = importlib.util.spec_from_file_location("tls_certs", ROOT / "tests" / "tls_certs.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["tls_certs"] = module  # its dataclass looks its module up while it is made
    spec.loader.exec_module(module)
    return module


TOKEN = "bench-robot1-7c1f0e2a9b"
STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
         ("at", "robot1", "node1")]
TASKS = [("unload", "robot1", "block1", "node11")]


def plan_request() -> clamr.Message:
    return clamr.request_plan(domain="forklift", problem="bench", state=STATE, tasks=TASKS)


async def connect(port: int, prefix: str, tls: ssl.SSLContext | None, token: str | None) -> ClamrClient:
    client = await ClamrClient.connect("localhost", port, sender="robot1", id_prefix=prefix, keepalive_s=None,
                                       ssl=tls)
    if token is not None:
        await authenticate(client, "robot1", token)
    return client


async def measure(setups: list[tuple[str, WorkstationConfig, ssl.SSLContext | None, str | None]],
                  repeats: int) -> dict[str, tuple[float, float]]:
    """Every setup's server runs at once and the setups take turns, so a busy spell of the machine hits all alike."""
    connects: dict[str, list[float]] = {name: [] for name, *_ in setups}
    requests: dict[str, list[float]] = {name: [] for name, *_ in setups}
    async with contextlib.AsyncExitStack() as stack:
        servers = [await stack.enter_async_context(running_workstation(config)) for _, config, *_ in setups]
        kept = [await connect(ws.port, f"k{n}", tls, token) for n, (ws, (_, _, tls, token)) in
                enumerate(zip(servers, setups))]
        for i in range(repeats):
            for n, (ws, (name, _, tls, token)) in enumerate(zip(servers, setups)):
                started = time.perf_counter()
                client = await connect(ws.port, f"r{n}x{i}", tls, token)
                await client.request(plan_request())
                connects[name].append(time.perf_counter() - started)
                await client.aclose()
                started = time.perf_counter()
                await kept[n].request(plan_request())
                requests[name].append(time.perf_counter() - started)
        for client in kept:
            await client.aclose()
    return {name: (statistics.median(connects[name]) * 1000, statistics.median(requests[name]) * 1000)
            for name in connects}


async def main(repeats: int) -> int:
    certs = _tls_certs()
    if certs.OPENSSL is None:
        print("openssl is not on PATH: the certificates cannot be made; nothing measured")
        return 1
    with tempfile.TemporaryDirectory(prefix="link-bench-") as folder:
        pki = certs.make_pki(Path(folder) / "pki")
        tokens = Path(folder) / "tokens"
        tokens.write_text(f"robot1 {TOKEN}\n", encoding="utf-8")
        tokens.chmod(0o600)
        # Plans are made in the server itself (a generous inline budget), so that no worker round trip,
        # taken or not, hides what the link costs.
        base = WorkstationConfig(answer_cache_count=0, rate_per_s=1e6, rate_burst=10**6, inline_budget_ms=1000.0,
                                 max_connections_per_host=None)
        tls = {"tls_cert": pki.server_cert, "tls_key": pki.server_key}
        setups = [
            ("plain TCP", base, None, None),
            ("TLS", replace(base, **tls), client_context(pki.ca), None),
            ("TLS + token", replace(base, **tls, tokens_file=tokens), client_context(pki.ca), TOKEN),
            ("mutual TLS + token", replace(base, **tls, tokens_file=tokens, tls_client_ca=pki.ca),
             client_context(pki.ca, pki.client_cert, pki.client_key), TOKEN),
        ]
        rows = await measure(setups, repeats)
    print(f"link_security.py --repeats {repeats}: medians over {repeats} runs, embedded planner in the server, "
          "loopback, setups taking turns")
    print(f"{'setup':<20} {'connect+plan ms':>16} {'ratio':>6} {'request ms':>11} {'ratio':>6}")
    plain_connect, plain_request = rows["plain TCP"]
    for name, (connect_ms, request_ms) in rows.items():
        print(f"{name:<20} {connect_ms:>16.3f} {connect_ms / plain_connect:>6.2f} {request_ms:>11.3f} "
              f"{request_ms / plain_request:>6.2f}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200, help="runs per figure (default 200)")
    sys.exit(asyncio.run(main(parser.parse_args().repeats)))
