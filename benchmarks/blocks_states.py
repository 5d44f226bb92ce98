"""Blocks-world problems as plain data, written out for SHOP2's domain and for GTPyhop.

One :class:`BlocksProblem` (where each block is, where it must end up, which
blocks must end up clear) is the single source both planners are given, so
they plan from the same states: :func:`shop2_problem_text` writes it for
SHOP2's ``block2.lisp``, and the GTPyhop benchmark builds its ``State`` and
``Multigoal`` from the same dictionaries.  Problems come from SHOP2's own
problem files (:func:`from_shop2_file`), from GTPyhop's ``blocks_htn``
examples (:func:`gtpyhop_bw_large_d`) and from a seeded generator
(:func:`random_problem`).  :func:`check_plan` is an independent simulator: it
replays a plan with the four blocks-world actions' own rules and checks the
goal, so neither planner's code judges its own plan.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path

__all__ = ["BlocksProblem", "from_shop2_file", "gtpyhop_bw_large_d", "random_problem", "shop2_problem_text",
           "check_plan", "PlanCheckError"]

TABLE = "table"


class PlanCheckError(Exception):
    """A plan that does not replay, or does not reach the goal."""


@dataclass(frozen=True)
class BlocksProblem:
    """Where each block is (another block or ``table``) and where it must be."""

    name: str
    pos: dict[str, str]
    goal_pos: dict[str, str]
    goal_clear: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.pos)


def _clear(pos: dict[str, str]) -> set[str]:
    under = set(pos.values())
    return {b for b in pos if b not in under}


def shop2_problem_text(p: BlocksProblem) -> str:
    """P as a ``make-problem`` form for SHOP2's ``blocks-normal`` domain (``block2.lisp``)."""
    facts = ["(arm-empty)"] + [f"(block {b})" for b in p.pos]
    for b, under in p.pos.items():
        facts.append(f"(on-table {b})" if under == TABLE else f"(on {b} {under})")
    facts += [f"(clear {b})" for b in p.pos if b in _clear(p.pos)]
    goals = [f"(on-table {b})" if u == TABLE else f"(on {b} {u})" for b, u in p.goal_pos.items()]
    goals += [f"(clear {b})" for b in p.goal_clear]
    return (f"(make-problem '{p.name} 'blocks-normal\n  '({' '.join(facts)})\n"
            f"  '((achieve-goals ({' '.join(goals)}))))\n")


def from_shop2_file(path: Path) -> BlocksProblem:
    """The problem of one of SHOP2's blocks problem files (``problem100.lisp`` ...)."""
    import shop

    problems = shop.read_problems(path)
    (name, prob), = problems.items()
    pos: dict[str, str] = {}
    for fact in prob.state:
        if fact[0] == "ON":
            pos[str(fact[1]).lower()] = str(fact[2]).lower()
        elif fact[0] == "ON-TABLE":
            pos[str(fact[1]).lower()] = TABLE
    goal_pos: dict[str, str] = {}
    goal_clear: list[str] = []
    task = prob.tasks[1:] if prob.tasks and prob.tasks[0] == ":ORDERED" else prob.tasks
    goals = task[0][2] if task[0][0] == ":TASK" else task[0][1]
    for g in goals:
        if g[0] == "ON":
            goal_pos[str(g[1]).lower()] = str(g[2]).lower()
        elif g[0] == "ON-TABLE":
            goal_pos[str(g[1]).lower()] = TABLE
        elif g[0] == "CLEAR":
            goal_clear.append(str(g[1]).lower())
    return BlocksProblem(name.lower(), pos, goal_pos, tuple(goal_clear))


def gtpyhop_bw_large_d() -> BlocksProblem:
    """GTPyhop's 19-block example (``blocks_htn``'s ``bw_large_d``, from the SHOP distribution)."""
    pos = {1: 12, 12: 13, 13: TABLE, 11: 10, 10: 5, 5: 4, 4: 14, 14: 15, 15: TABLE, 9: 8, 8: 7, 7: 6, 6: TABLE,
           19: 18, 18: 17, 17: 16, 16: 3, 3: 2, 2: TABLE}
    goal = {15: 13, 13: 8, 8: 9, 9: 4, 4: TABLE, 12: 2, 2: 3, 3: 16, 16: 11, 11: 7, 7: 6, 6: TABLE}

    def name(x: object) -> str:
        return TABLE if x == TABLE else f"b{x}"

    return BlocksProblem("bw_large_d", {name(b): name(u) for b, u in pos.items()},
                         {name(b): name(u) for b, u in goal.items()}, ("b17", "b15", "b12"))


def _random_towers(blocks: list[str], rng: random.Random) -> dict[str, str]:
    order = blocks[:]
    rng.shuffle(order)
    pos: dict[str, str] = {}
    top: list[str] = []
    for b in order:
        if not top or rng.random() < 0.25:
            pos[b] = TABLE
            top.append(b)
        else:
            i = rng.randrange(len(top))
            pos[b] = top[i]
            top[i] = b
    return pos


def random_problem(n: int, seed: int) -> BlocksProblem:
    """N blocks in random towers, to be rebuilt into other random towers (every block has a goal)."""
    rng = random.Random(seed * 1_000_003 + n)
    blocks = [f"b{i}" for i in range(1, n + 1)]
    pos = _random_towers(blocks, rng)
    goal = _random_towers(blocks, rng)
    return BlocksProblem(f"bw_rand_{n}_{seed}", pos, goal, tuple(sorted(_clear(goal))))


def check_plan(p: BlocksProblem, plan: list[tuple[str, ...]]) -> None:
    """Replay PLAN (steps ``(action, block...)``, lower case) from P's state; raise unless it reaches P's goal."""
    pos = dict(p.pos)
    holding: str | None = None

    def clear(b: str) -> bool:
        return b != holding and all(u != b for u in pos.values())

    for i, step in enumerate(plan):
        act, args = step[0], step[1:]
        ok = False
        if act == "pickup":
            b, = args
            ok = holding is None and pos.get(b) == TABLE and clear(b)
        elif act == "unstack":
            b, c = args
            ok = holding is None and pos.get(b) == c and c != TABLE and clear(b)
        elif act == "putdown":
            b, = args
            ok = holding == b
        elif act == "stack":
            b, c = args
            ok = holding == b and c in pos and c != b and clear(c)
        if not ok:
            raise PlanCheckError(f"{p.name}: step {i} {step} does not apply")
        if act in ("pickup", "unstack"):
            del pos[args[0]]
            holding = args[0]
        else:
            pos[args[0]] = TABLE if act == "putdown" else args[1]
            holding = None
    if holding is not None:
        raise PlanCheckError(f"{p.name}: the plan ends holding {holding}")
    for b, u in p.goal_pos.items():
        if pos[b] != u:
            raise PlanCheckError(f"{p.name}: {b} ends on {pos[b]}, the goal is {u}")
    for b in p.goal_clear:
        if not clear(b):
            raise PlanCheckError(f"{p.name}: {b} ends covered, the goal is clear")
