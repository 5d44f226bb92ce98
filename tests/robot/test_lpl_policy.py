"""The domain policy seam: the job runner asks the domain what a failed POB means.

The forklift policy's re-plans are exercised end to end in
``tests/integration/test_robot_replanning.py``; here, its task rewriting on
its own, the choice of policy by domain, and a job run (real physics, plans
from the onboard planner) under a policy of another domain.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence

import pytest

import warehouse_maps as wm
from robot.agent import AgentConfig, RobotAgent
from robot.bbl import FailureReason
from robot.errors import LplError, UnknownDomainError
from robot.lpl import (
    NOTHING,
    Atom,
    DomainPolicy,
    ForkliftPolicy,
    JobReport,
    JobRunner,
    PobOrder,
    RecoveryActions,
    WorldModel,
    policy_for,
)
from robot.world import Rect

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")


def _world(holding: str = NOTHING) -> WorldModel:
    world = WorldModel.from_map(wm.load_map("forklift"), "robot1")
    world.observe_holding(holding)
    return world


def test_forklift_tasks_are_unchanged_while_the_gripper_is_empty() -> None:
    tasks = [TASK, ("GOTO", "ROBOT1", "NODE3")]
    assert ForkliftPolicy().remaining_tasks(tasks, _world()) == tasks


def test_forklift_task_whose_box_is_held_becomes_goto_and_putdown() -> None:
    other = ("UNLOAD", "ROBOT1", "BLOCK2", "NODE12")
    assert ForkliftPolicy().remaining_tasks([TASK, other], _world("BLOCK1")) == [
        ("GOTO", "ROBOT1", "NODE11"),
        ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
        other,
    ]


def test_policy_is_chosen_by_domain_in_any_case() -> None:
    assert isinstance(policy_for("forklift"), ForkliftPolicy)
    assert isinstance(policy_for("FORKLIFT"), ForkliftPolicy)
    with pytest.raises(UnknownDomainError, match=r"among \['fleet', 'forklift'\], found 'logistics'"):
        policy_for("logistics")


def test_a_robot_for_a_domain_without_a_policy_is_refused_at_start() -> None:
    with pytest.raises(UnknownDomainError, match="found 'logistics'"):
        RobotAgent(AgentConfig(onboard_fallback=True, domain="logistics"))


class _GiveUpPolicy:
    """Another domain's rules: a failed POB ends the job, after saying what failed."""

    def __init__(self) -> None:
        self.failed: list[tuple[PobOrder, FailureReason]] = []
        self.rewrites = 0

    def remaining_tasks(self, tasks: Sequence[Atom], world: WorldModel) -> list[Atom]:
        self.rewrites += 1
        return list(tasks)

    async def recover(self, failed: PobOrder, reason: FailureReason, robot: RecoveryActions) -> None:
        self.failed.append((failed, reason))
        raise LplError(f"{failed.name} at {failed.node} failed ({reason.value}); this domain does not recover")


def _run_blocked_job(policy: DomainPolicy | None) -> tuple[RobotAgent, JobReport]:
    """The paper's job with a crate on the track node4-node5, which its first plan drives."""

    async def scenario() -> tuple[RobotAgent, JobReport]:
        agent = RobotAgent(AgentConfig(onboard_fallback=True))
        agent.world.add_obstacle("crate", Rect(0.72, 0.96, 0.80, 1.04))
        runner = JobRunner(agent.lpl, agent.bbl, policy=policy)
        await agent.start()
        try:
            return agent, await runner.run([TASK])
        finally:
            await agent.close()

    return asyncio.run(asyncio.wait_for(scenario(), 120))


def test_the_runner_defers_to_the_policy_it_is_given() -> None:
    policy = _GiveUpPolicy()
    agent, report = _run_blocked_job(policy)
    assert not report.ok
    assert report.failure == "FOLLOW_LINE at node4 failed (blocked); this domain does not recover"
    [(order, reason)] = policy.failed
    assert (order.name, order.node, order.end_node, reason) == ("FOLLOW_LINE", "node4", "node5", FailureReason.BLOCKED)
    assert policy.rewrites == 0 and report.replans == 0
    # The forklift's recovery did not run: no track was marked, no reversal driven.
    assert agent.lpl.translator.blocked == set()
    assert report.pobs == ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE"]  # node1 to node4


def test_by_default_the_runner_recovers_as_the_forklift_does() -> None:
    agent, report = _run_blocked_job(None)
    assert report.ok, report.failure
    assert report.replans == 1
    assert agent.lpl.translator.blocked == {frozenset(("node4", "node5"))}
    # The reversal back to node4 ran between the two plans.
    assert report.pobs[4:7] == ["TURN_RIGHT", "TURN_RIGHT", "FOLLOW_LINE"]
    assert agent.world.box_place("block1") == "node11"
