"""Asking for a plan that the real SHOP2 recorded, three ways: our CLI, a workstation, the oracle.

Several test files hold a small domain under ``data/`` with the plans the
real SHOP2 gave (``*.plan``, the steps one per line). Each asks our
``python -m shop``, a workstation over a real loopback socket and, where
SBCL is installed, the oracle script for those plans; the asking is the
same everywhere, so it lives here and each test keeps its own assertions.
"""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from shared_dirs import ORACLE

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.shop2_output import read_forms

REPO = Path(__file__).resolve().parents[2]
__all__ = ["REPO", "embedded_plan", "oracle_run", "recorded_steps", "shop_cli", "workstation_plan"]


def recorded_steps(text: str) -> list[Any]:
    """A recorded plan's text as the tuples a CLAMR plan's steps decode to."""
    return [tuple(s) for s in read_forms(text)]  # type: ignore[arg-type]


def shop_cli(domain: Path, problems: Path, problem: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    """``python -m shop DOMAIN PROBLEMS PROBLEM --format steps``, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "shop", str(domain), str(problems), problem, "--format", "steps"],
                          capture_output=True, text=True, timeout=120, check=False, cwd=cwd)


def oracle_run(domain: Path, problems: Path, problem: str) -> subprocess.CompletedProcess[str]:
    """The real SHOP2 under SBCL, through the oracle script (its output is in the ``*.plan`` format)."""
    return subprocess.run([str(ORACLE), "--timeout", "120", str(domain), str(problems), problem],
                          capture_output=True, text=True, timeout=180, check=False)


async def workstation_plan(domains: Path, *, domain: str, problem: str, state: list[Any], tasks: list[Any],
                           request_id: str, planner: str = "embedded", timeout_s: float = 60.0,
                           read_timeout_s: float = 120.0) -> list[Any]:
    """The steps a workstation serving ``domains`` over loopback answers a plan request with.

    Acknowledgements are read past; the answer must carry a plan (the
    assertion shows the whole answer where it does not).
    """
    config = WorkstationConfig(planner=planner, domains_dir=domains, concurrency=1, timeout_s=timeout_s)
    async with running_workstation(config) as ws:
        reader, writer = await asyncio.open_connection(ws.host, ws.port)
        request = clamr.request_plan(domain=domain, problem=problem, state=state, tasks=tasks, id=request_id,
                                     sender="robot1", receiver="workstation")
        writer.write(clamr.encode(request))
        await writer.drain()
        while True:
            answer = clamr.decode(await asyncio.wait_for(reader.readline(), read_timeout_s))
            assert isinstance(answer, clamr.Message)
            if answer.performative is not clamr.Performative.ACK_LEDGE:
                break
        writer.close()
        steps = clamr.plan_steps(answer)
        assert steps is not None, clamr.encode_text(answer)
        return [tuple(s) for s in steps]


def embedded_plan(domain_file: Path, folder: Path, tasks: list[Any]) -> list[Any]:
    """The steps the embedded backend answers for TASKS (no state) in the domain of DOMAIN_FILE.

    The file is copied into FOLDER, which the workstation serves; the
    domain is named after the file (``api.lisp`` defines ``api``).
    """
    shutil.copy(domain_file, folder / domain_file.name)
    name = domain_file.stem
    return asyncio.run(workstation_plan(folder, domain=name, problem="p", state=[], tasks=tasks,
                                        request_id=f"{name}-1"))
