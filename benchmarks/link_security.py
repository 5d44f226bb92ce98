"""What each protection of the CLAMR link costs, on loopback: TLS handshake, token check, TLS records.

Two figures per setup, each a median over repeats, side by side in one run:

- **connect**: open a connection (TCP, plus the TLS handshake), AUTHENTICATE
  when tokens are on, and get one plan: what a robot pays once per link;
- **request**: one REQUEST PLAN on an open connection (ACK-LEDGE and INFORM
  PLAN): what every further request pays.

Setups: plain TCP (the paper's), TLS, TLS with a token, mutual TLS with a
token. Ratios are against plain TCP. Certificates are made with ``openssl``
in a temporary folder. The server is an in-process workstation with the
embedded planner (the same for every setup); the answer cache is off so
that each request is planned.

    python benchmarks/link_security.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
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


async def measure(setup: str, config: WorkstationConfig, client_tls: object, token: str | None,
                  repeats: int) -> tuple[float, float]:
    connects: list[float] = []
    requests: list[float] = []
    async with running_workstation(config) as ws:
        for i in range(repeats):
            started = time.perf_counter()
            client = await ClamrClient.connect("localhost", ws.port, sender="robot1", id_prefix=f"r{i}",
                                               keepalive_s=None, ssl=client_tls)  # type: ignore[arg-type]
            if token is not None:
                await authenticate(client, "robot1", token)
            await client.request(plan_request())
            connects.append(time.perf_counter() - started)
            await client.aclose()
        client = await ClamrClient.connect("localhost", ws.port, sender="robot1", id_prefix="k",
                                           keepalive_s=None, ssl=client_tls)  # type: ignore[arg-type]
        if token is not None:
            await authenticate(client, "robot1", token)
        for _ in range(repeats):
            started = time.perf_counter()
            await client.request(plan_request())
            requests.append(time.perf_counter() - started)
        await client.aclose()
    return statistics.median(connects) * 1000, statistics.median(requests) * 1000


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
        base = WorkstationConfig(answer_cache_count=0, rate_per_s=1e6, rate_burst=10**6)
        tls = {"tls_cert": pki.server_cert, "tls_key": pki.server_key}
        setups = [
            ("plain TCP", base, None, None),
            ("TLS", replace(base, **tls), client_context(pki.ca), None),
            ("TLS + token", replace(base, **tls, tokens_file=tokens), client_context(pki.ca), TOKEN),
            ("mutual TLS + token", replace(base, **tls, tokens_file=tokens, tls_client_ca=pki.ca),
             client_context(pki.ca, pki.client_cert, pki.client_key), TOKEN),
        ]
        rows = [(name, *await measure(name, config, ctx, token, repeats)) for name, config, ctx, token in setups]
    print(f"link_security.py --repeats {repeats}: medians over {repeats} runs, embedded planner, loopback")
    print(f"{'setup':<20} {'connect+plan ms':>16} {'ratio':>6} {'request ms':>11} {'ratio':>6}")
    plain_connect, plain_request = rows[0][1], rows[0][2]
    for name, connect, request in rows:
        print(f"{name:<20} {connect:>16.3f} {connect / plain_connect:>6.2f} {request:>11.3f} "
              f"{request / plain_request:>6.2f}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200, help="runs per figure (default 200)")
    sys.exit(asyncio.run(main(parser.parse_args().repeats)))
