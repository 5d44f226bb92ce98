"""SHOP2's exported helpers (``variablep``, ``groundp`` ...) in a domain's Lisp (issue 28, item 1).

``data/shop_api/api.lisp`` calls each helper from ``assign`` and from its
own ``defun`` forms and records what it got in the plan's steps, so the plan
is the helpers' answers. The recorded plans (``api.P.plan``) are the real
SHOP2's, re-asked from the oracle where SBCL is installed; our planner must
give them through ``python -m shop``'s defaults and through the workstation's
embedded backend over a real socket.
"""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from shared_dirs import ORACLE, needs_oracle

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.shop2_output import read_forms

DATA = Path(__file__).resolve().parent / "data" / "shop_api"
DOMAIN = DATA / "api.lisp"
PROBLEMS = {"p1": "top", "p2": "top2"}
REPO = Path(__file__).resolve().parents[2]


def recorded(problem: str) -> str:
    return (DATA / f"api.{problem}.plan").read_text(encoding="utf-8")


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_python_m_shop_gives_shop2s_answers(problem: str) -> None:
    done = subprocess.run([sys.executable, "-m", "shop", str(DOMAIN), str(DOMAIN), problem, "--format", "steps"],
                          capture_output=True, text=True, timeout=120, check=False, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)


async def _embedded_plan(domains: Path, task: str) -> list[Any]:
    config = WorkstationConfig(planner="embedded", domains_dir=domains, concurrency=1, timeout_s=60.0)
    async with running_workstation(config) as ws:
        reader, writer = await asyncio.open_connection(ws.host, ws.port)
        request = clamr.request_plan(domain="api", problem="p", state=[], tasks=[(task,)], id="api-1",
                                     sender="robot1", receiver="workstation")
        writer.write(clamr.encode(request))
        await writer.drain()
        while True:
            answer = clamr.decode(await asyncio.wait_for(reader.readline(), 120))
            assert isinstance(answer, clamr.Message)
            if answer.performative is not clamr.Performative.ACK_LEDGE:
                break
        writer.close()
        steps = clamr.plan_steps(answer)
        assert steps is not None, clamr.encode_text(answer)
        return [tuple(s) for s in steps]


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_embedded_backend_gives_shop2s_answers(problem: str, tmp_path: Path) -> None:
    shutil.copy(DOMAIN, tmp_path / "api.lisp")
    steps = asyncio.run(_embedded_plan(tmp_path, PROBLEMS[problem]))
    assert steps == [tuple(s) for s in read_forms(recorded(problem))]  # type: ignore[arg-type]


@needs_oracle
@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_recorded_answers_are_shop2s(problem: str) -> None:
    done = subprocess.run([str(ORACLE), "--timeout", "120", str(DOMAIN), str(DOMAIN), problem],
                          capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)
