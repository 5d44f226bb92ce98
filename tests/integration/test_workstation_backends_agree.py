"""Every planner backend returns the same plan for the same problem.

The forklift problem of the paper and two SHOP2 example problems (toy
basic-example and Depots pfile1) are sent over a real socket to a real
workstation running each backend in turn; the plans must agree with each
other and, for the SHOP2 examples, with SHOP2's reference plans. The SHOP2
example domains are read from the SHOP2 tree at test time (they are defined
inside Lisp functions there, so the ``defdomain`` form is cut out into a
registry file); SBCL backends are skipped, with the reason, without SBCL.
"""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path
from typing import Any

import pytest
from shared_dirs import EXAMPLES, REFERENCE_PLANS, missing

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.registry import _strip_comments
from workstation.sbcl_image import sbcl_available
from workstation.shop2_output import read_forms as read_all

REPO = Path(__file__).resolve().parents[2]
REFERENCE = REFERENCE_PLANS
SBCL_OK, SBCL_WHY = sbcl_available()

pytestmark = pytest.mark.skipif(not EXAMPLES.is_dir(), reason=missing("SHOP2's examples", EXAMPLES))


def cut_form(text: str, head: str) -> str:
    """The first top-level-or-nested ``(head ...)`` form of ``text``, comments removed."""
    clean = _strip_comments(text)
    start = clean.lower().index("(" + head)
    depth, i, in_string = 0, start, False
    while True:
        ch = clean[i]
        if in_string:
            if ch == "\\":
                i += 1
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                return clean[start : i + 1]
        i += 1


def problem_parts(path: Path) -> tuple[list[Any], list[Any]]:
    (form,) = read_all(cut_form(path.read_text(), "defproblem"))
    assert isinstance(form, tuple)
    return list(form[3]), list(form[4])  # type: ignore[arg-type]


def reference_plan(path: Path) -> list[tuple[Any, ...]]:
    return [tuple(step) for step in read_all(path.read_text())]  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def registry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("domains")
    shutil.copy(REPO / "shop" / "domains" / "forklift.lisp", directory / "forklift.lisp")
    for name, source in (("basic-example", EXAMPLES / "toy" / "basic-example.lisp"),
                         ("depot", EXAMPLES / "depots" / "depots.lisp")):
        # Depots takes its goal list apart by unification: its operator declares it a pattern argument.
        declared = ";;; pattern-arguments: (achieve-goals 1)\n" if name == "depot" else ""
        (directory / f"{name}.lisp").write_text(declared + cut_form(source.read_text(), "defdomain") + "\n")
    return directory


FORKLIFT = ("forklift", "example",
            [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
             ("at", "robot1", "node1")],
            [("unload", "robot1", "block1", "node11")])


def problems() -> list[tuple[str, str, list[Any], list[Any]]]:
    basic_state, basic_tasks = problem_parts(EXAMPLES / "toy" / "basic-example.lisp")
    depot_state, depot_tasks = problem_parts(EXAMPLES / "depots" / "pfile1.lisp")
    return [FORKLIFT, ("basic-example", "problem1", basic_state, basic_tasks),
            ("depot", "pfile1", depot_state, depot_tasks)]


BACKENDS = [
    pytest.param("embedded"),
    pytest.param("fork"),
    pytest.param("sbcl", marks=pytest.mark.skipif(not SBCL_OK, reason=f"SBCL backends unavailable: {SBCL_WHY}")),
    pytest.param("sbcl-pool", marks=pytest.mark.skipif(not SBCL_OK, reason=f"SBCL backends unavailable: {SBCL_WHY}")),
]


async def plans_from(planner: str, registry: Path) -> list[list[tuple[Any, ...]]]:
    cfg = WorkstationConfig(planner=planner, domains_dir=registry, concurrency=1, timeout_s=60.0)
    async with running_workstation(cfg) as ws:
        reader, writer = await asyncio.open_connection(ws.host, ws.port, limit=8 * 1024 * 1024)
        results = []
        for index, (domain, problem, state, tasks) in enumerate(problems()):
            request = clamr.request_plan(domain=domain, problem=problem, state=state, tasks=tasks,
                                         id=f"agree-{index}", sender="robot1", receiver="workstation")
            writer.write(clamr.encode(request))
            await writer.drain()
            ack = clamr.decode(await asyncio.wait_for(reader.readline(), 120))
            answer = clamr.decode(await asyncio.wait_for(reader.readline(), 120))
            assert isinstance(ack, clamr.Message) and isinstance(answer, clamr.Message)
            steps = clamr.plan_steps(answer)
            assert steps is not None, f"{planner} {domain}: {clamr.encode_text(answer)}"
            results.append([tuple(s) for s in steps])
        writer.close()
        return results


_seen: dict[str, list[list[tuple[Any, ...]]]] = {}


@pytest.mark.parametrize("planner", BACKENDS)
def test_backend_gives_the_reference_plans(planner: str, registry: Path) -> None:
    plans = asyncio.run(asyncio.wait_for(plans_from(planner, registry), 300))
    forklift, basic, depot = plans
    assert forklift == [("!MOVE", "ROBOT1", "NODE1", "NODE6"), ("!PICKUP", "ROBOT1", "BLOCK1"),
                        ("!MOVE", "ROBOT1", "NODE6", "NODE11"), ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11")]
    assert basic == reference_plan(REFERENCE / "toy" / "basic-example.problem1.plan")
    assert depot == reference_plan(REFERENCE / "depots" / "pfile1.plan")
    _seen[planner] = plans
    for other, other_plans in _seen.items():
        assert other_plans == plans, f"{planner} and {other} disagree"
