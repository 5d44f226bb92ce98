"""The SBCL backends against the real SHOP2 2.11 (skipped, with the reason, without SBCL).

SHOP2 is compiled once into the user cache by the workstation's own loader;
these tests run the paper's fork-per-request path and the warm pool on the
shipped forklift domain and on domains that make SHOP2 hang, die, flood its
output, print garbage or signal a Lisp error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import psutil
import pytest
from ws_testkit import (
    FORKLIFT_PLAN,
    ITEMS,
    SHOP_DOMAINS,
    Robot,
    failure_code,
    make_registry,
    needs_sbcl,
    run,
    steps_of,
)

from workstation import WorkstationConfig, running_workstation
from workstation.errors import SetupError
from workstation.sbcl_image import SbclSettings, find_shop2_home, prepare_image
from workstation.shop2_output import parse_shop2_output

pytestmark = [pytest.mark.sbcl, needs_sbcl]

#: How long one test's event loop may run before it fails instead of hanging (ws_testkit.run).
RUN_BOUND_S = 180.0


def test_a_missing_shop2_tree_is_a_clear_setup_error(tmp_path: Path) -> None:
    with pytest.raises(SetupError, match="expected a SHOP2 source tree holding shop2.asd"):
        find_shop2_home(tmp_path)


@pytest.mark.parametrize("mode", ["core", "fasl"])
def test_run_once_prints_shop2s_own_output_for_the_papers_problem(tmp_path: Path, mode: str) -> None:
    import subprocess

    image = prepare_image(SbclSettings())
    assert image.core.is_file()
    problem = tmp_path / "example.lisp"
    problem.write_text((SHOP_DOMAINS / "forklift-example.lisp").read_text())
    result = subprocess.run(image.run_once_command(SHOP_DOMAINS / "forklift.lisp", problem, "example", mode),
                            capture_output=True, text=True, timeout=120, env=image.loader_env())
    assert result.returncode == 0, result.stderr
    assert "Defining domain FORKLIFT" in result.stdout
    run_ = parse_shop2_output(result.stdout).run_for("EXAMPLE")
    assert [list(s) for s in run_.plans[0].steps] == [list(s) for s in FORKLIFT_PLAN]
    assert run_.totals is not None and run_.totals.plans == 1


def _cfg(tmp_path: Path, planner: str, **kw: Any) -> WorkstationConfig:
    domains = make_registry(tmp_path / "domains", "faults.lisp", "endless.lisp")
    return WorkstationConfig(domains_dir=domains, planner=planner, **kw)


@pytest.mark.parametrize("planner", ["sbcl", "sbcl-pool"])
def test_plans_and_no_plan_through_the_server(tmp_path: Path, planner: str) -> None:
    async def body() -> None:
        async with running_workstation(_cfg(tmp_path, planner, concurrency=1)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            assert answer.param("backend").name == planner
            _, none = await robot.ask_plan(state=[("at", "robot1", "node1")])
            assert failure_code(none) == "no-plan"
            _, err = await robot.ask_plan(domain="faults", tasks=[("lisp-error",)], state=[])
            assert failure_code(err) == "planner-crashed"
            assert "deliberate failure in the domain" in str(err.param("reason"))
            await robot.close()

    run(body(), RUN_BOUND_S)


@pytest.mark.parametrize(
    ("task", "code", "words"),
    [
        ("hang", "timeout", "killed and replaced"),
        ("die", "planner-crashed", "dead (exit 7)"),
        ("flood", "planner-output", "floods"),
        ("garbage", "planner-output", "expected"),
    ],
)
def test_pool_processes_that_hang_die_flood_or_babble_are_replaced(tmp_path: Path, task: str, code: str,
                                                                  words: str) -> None:
    async def body() -> None:
        cfg = _cfg(tmp_path, "sbcl-pool", concurrency=1, timeout_s=2.0 if task == "hang" else 30.0,
                   max_planner_output_bytes=1024 * 1024)
        async with running_workstation(cfg) as ws:
            pool = ws.server.backend.pool  # type: ignore[attr-defined]
            (before,) = pool.pids()
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="faults", tasks=[(task,)], state=[])
            assert failure_code(answer) == code, answer
            assert words in str(answer.param("reason"))
            _, again = await robot.ask_plan(timeout_s=60)
            assert steps_of(again) == FORKLIFT_PLAN
            if task != "garbage":  # garbage is a bad answer, not a broken process
                assert pool.pids() != [before] and not psutil.pid_exists(before)
            await robot.close()
        assert psutil.Process().children(recursive=True) == []

    run(body(), RUN_BOUND_S)


def test_sbcl_fork_times_out_an_endless_search(tmp_path: Path) -> None:
    async def body() -> None:
        async with running_workstation(_cfg(tmp_path, "sbcl", concurrency=1, timeout_s=1.0)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="endless", state=ITEMS, tasks=[("search-forever",)])
            assert failure_code(answer) == "timeout"
            await robot.close()
        assert psutil.Process().children(recursive=True) == []

    run(body(), RUN_BOUND_S)
