"""The GTPyhop benchmark's problems and simulator: one state for both planners, plans judged independently."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import shop

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from blocks_states import (  # noqa: E402
    PlanCheckError,
    check_plan,
    gtpyhop_bw_large_d,
    random_problem,
    shop2_problem_text,
)
from shop_suites import EXAMPLES, SKIP_REASON, available  # noqa: E402

needs_suites = pytest.mark.skipif(not available(), reason=SKIP_REASON)


def _our_plan(n: int, seed: int) -> tuple[object, list[tuple[str, ...]]]:
    p = random_problem(n, seed) if n else gtpyhop_bw_large_d()
    domain = shop.read_domain(EXAMPLES / "blocks" / "block2.lisp", check=False)
    result = shop.find_plans(domain, shop.read_problems(shop2_problem_text(p))[p.name.upper()], plan_tree=False)
    steps = [(str(s[0]).lstrip("!").lower(),) + tuple(str(a).lower() for a in s[1:]) for s in result.plans[0].steps
             if s[0] in ("!PICKUP", "!PUTDOWN", "!STACK", "!UNSTACK")]
    return p, steps


@needs_suites
@pytest.mark.parametrize(("n", "seed"), [(0, 0), (30, 1), (30, 2)])
def test_our_plans_for_the_benchmark_states_replay_to_the_goal(n: int, seed: int) -> None:
    p, steps = _our_plan(n, seed)
    assert steps
    check_plan(p, steps)  # type: ignore[arg-type]


@needs_suites
def test_the_simulator_rejects_a_plan_that_skips_a_step_or_stops_short() -> None:
    p, steps = _our_plan(30, 1)
    with pytest.raises(PlanCheckError, match="does not apply"):
        check_plan(p, steps[1:])  # type: ignore[arg-type]
    with pytest.raises(PlanCheckError):
        check_plan(p, steps[:-2])  # type: ignore[arg-type]


def test_random_problems_are_seeded_and_sized() -> None:
    a, b = random_problem(50, 3), random_problem(50, 3)
    assert a == b and a.size == 50 and set(a.goal_pos) == set(a.pos)
    assert random_problem(50, 4) != a


def test_the_shop3_benchmark_says_why_it_skips_without_sbcl(tmp_path: Path) -> None:
    env = dict(os.environ, PATH=str(tmp_path))  # no sbcl on this PATH
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "shop_vs_shop3.py"), "--quick"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, env=env, check=False)
    assert done.returncode == 0, done.stderr
    assert "skipped: sbcl is not installed" in done.stderr
