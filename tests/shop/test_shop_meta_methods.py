"""A method whose task list is one task with a rest variable, ``(method . ?args)`` (issue 28, item 2).

``data/meta/meta.lisp`` hands a compound task, an operator, an ``:immediate``
task and a second branch their arguments through a dotted rest, with no
argument, one, two and three. The recorded plans (``meta.P.plan``) are the
real SHOP2's, re-asked from the oracle where SBCL is installed; our planner
must give them through ``python -m shop``'s defaults and through the
workstation's embedded backend over a real socket. Problem ``p3`` passes
``pair`` one argument where it takes two: SHOP2 stops with its arity error,
and so does our planner.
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

DATA = Path(__file__).resolve().parent / "data" / "meta"
DOMAIN = DATA / "meta.lisp"
PROBLEMS = {"p1": [("top",)], "p2": [("metamethod", 1, 2)]}
REPO = Path(__file__).resolve().parents[2]


def recorded(problem: str) -> str:
    return (DATA / f"meta.{problem}.plan").read_text(encoding="utf-8")


def shop_cli(problem: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shop", str(DOMAIN), str(DOMAIN), problem, "--format", "steps"],
                          capture_output=True, text=True, timeout=120, check=False, cwd=REPO)


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_python_m_shop_gives_shop2s_plan(problem: str) -> None:
    done = shop_cli(problem)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # read without a finding
    assert done.stdout == recorded(problem)


def test_a_rest_of_the_wrong_arity_is_shop2s_arity_error() -> None:
    done = shop_cli("p3")
    assert done.returncode == 2
    assert "arity mismatch: task (PAIR 1) has 1 arguments, method (PAIR ?A ?B) takes 2" in done.stderr


async def _embedded_plan(domains: Path, tasks: list[Any]) -> list[Any]:
    config = WorkstationConfig(planner="embedded", domains_dir=domains, concurrency=1, timeout_s=60.0)
    async with running_workstation(config) as ws:
        reader, writer = await asyncio.open_connection(ws.host, ws.port)
        request = clamr.request_plan(domain="meta", problem="p", state=[], tasks=tasks, id="meta-1",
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
def test_the_embedded_backend_gives_shop2s_plan(problem: str, tmp_path: Path) -> None:
    shutil.copy(DOMAIN, tmp_path / "meta.lisp")
    steps = asyncio.run(_embedded_plan(tmp_path, PROBLEMS[problem]))
    assert steps == [tuple(s) for s in read_forms(recorded(problem))]  # type: ignore[arg-type]


@needs_oracle
@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_the_recorded_plans_are_shop2s(problem: str) -> None:
    done = subprocess.run([str(ORACLE), "--timeout", "120", str(DOMAIN), str(DOMAIN), problem],
                          capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout == recorded(problem)
