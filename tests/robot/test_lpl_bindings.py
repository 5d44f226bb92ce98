"""Binding files: plan steps to POBs as data (which operator is a route, a pickup, a putdown, a no-op)."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_lpl_translate import FIG8_PLAN, FIG9_POBS

import warehouse_maps as wm
from robot.errors import BindingFileError, TranslationError, UnknownDomainError, WorldMismatchError
from robot.lpl import NOTHING, NodePose, Translator, WorldModel, policy_for
from robot.lpl.binding_policy import BindingPolicy
from robot.lpl.bindings import bundled_bindings, bundled_domains, load_bindings, read_bindings

FORKLIFT = wm.load_map("forklift")

#: A user's domain: every operator renamed, the arguments in another order, one no-op.
HAUL = """\
; a user's own domain
(domain haul)
(route (!drive ?to ?robot ?from))   ; the destination first
(pickup (!lift ?robot ?block))
(putdown (!lower ?place ?block ?robot))
(noop (!beep ?robot ?times))
(resume (haul ?robot ?block ?place)
        (goto ?robot ?place)
        (!lower ?place ?block ?robot))
"""
HAUL_PLAN = [
    ("!BEEP", "ROBOT1", "TWICE"),
    ("!DRIVE", "NODE6", "ROBOT1", "NODE1"),
    ("!LIFT", "ROBOT1", "BLOCK1"),
    ("!DRIVE", "NODE11", "ROBOT1", "NODE6"),
    ("!LOWER", "NODE11", "BLOCK1", "ROBOT1"),
]


def test_the_shipped_forklift_file_gives_fig9_exactly() -> None:
    bindings = bundled_bindings("forklift")
    assert [b.kind for b in bindings.operators.values()] == ["route", "pickup", "putdown"]
    steps = Translator(FORKLIFT, "robot1", bindings).translate_plan(FIG8_PLAN, NodePose("node1", "north"))
    assert [p.name for s in steps for p in s.pobs] == FIG9_POBS


def test_shipped_domains_and_their_policies() -> None:
    assert bundled_domains() == ["fleet", "forklift"]
    fleet = bundled_bindings("FLEET")
    assert fleet.domain == "FLEET" and fleet.kind_of(("!!ARRIVE", "BOX3", "N06", "BOX1")) == "noop"
    assert isinstance(policy_for("fleet"), BindingPolicy)
    with pytest.raises(UnknownDomainError, match=r"among \['fleet', 'forklift'\], found 'haul'"):
        policy_for("haul")


def test_a_user_domain_with_renamed_operators_translates_like_the_forklift() -> None:
    bindings = read_bindings(HAUL, "haul.bindings", "haul")
    steps = Translator(FORKLIFT, "robot1", bindings).translate_plan(HAUL_PLAN, NodePose("node1", "north"))
    assert [len(s.pobs) for s in steps] == [0, 7, 2, 8, 2]
    assert [p.name for s in steps for p in s.pobs] == FIG9_POBS
    assert steps[0].pose_after == NodePose("node1", "north")      # the no-op leaves the robot where it is
    assert steps[-1].pose_after == NodePose("node11", "south")
    assert steps[2].pobs[-1].block == "block1"


def test_the_world_model_believes_effects_by_kind() -> None:
    bindings = read_bindings(HAUL, "haul.bindings")
    world = WorldModel.from_map(FORKLIFT, "robot1")
    world.bindings = bindings
    translated = Translator(FORKLIFT, "robot1", bindings).translate_plan(HAUL_PLAN, world.pose, world.cargo)
    for step, done in zip(HAUL_PLAN[:3], translated):
        world.apply_step(step, done.pose_after)
    assert world.holding == "BLOCK1" and "BLOCK1" not in world.cargo
    for step, done in zip(HAUL_PLAN[3:], translated[3:]):
        world.apply_step(step, done.pose_after)
    assert world.holding == NOTHING and world.cargo["BLOCK1"] == "node11"


def test_steps_are_checked_against_the_bindings() -> None:
    translator = Translator(FORKLIFT, "robot1", read_bindings(HAUL, "haul.bindings"))
    start = NodePose("node1", "north")
    with pytest.raises(TranslationError, match=r"expected a step of !drive, !lift, !lower or !beep, found \(!MOVE"):
        translator.translate_step(("!MOVE", "ROBOT1", "NODE1", "NODE6"), start)
    with pytest.raises(TranslationError, match=r"expected \(!DRIVE to robot from\), found \(!DRIVE NODE6 ROBOT1\)"):
        translator.translate_step(("!DRIVE", "NODE6", "ROBOT1"), start)
    with pytest.raises(TranslationError, match="is for ROBOT2, expected ROBOT1"):
        translator.translate_step(("!BEEP", "ROBOT2", "ONCE"), start)
    with pytest.raises(WorldMismatchError, match="puts down at node11, but the robot is at node1"):
        translator.translate_step(("!LOWER", "NODE11", "BLOCK1", "ROBOT1"), start)


def test_resume_rules_rewrite_a_task_whose_box_is_held() -> None:
    policy = BindingPolicy(read_bindings(HAUL, "haul.bindings"))
    world = WorldModel.from_map(FORKLIFT, "robot1")
    task, other = ("HAUL", "ROBOT1", "BLOCK1", "NODE11"), ("HAUL", "ROBOT1", "BLOCK2", "NODE12")
    assert policy.remaining_tasks([task, other], world) == [task, other]
    world.observe_holding("BLOCK1")
    assert policy.remaining_tasks([task, other], world) == [
        ("GOTO", "ROBOT1", "NODE11"), ("!LOWER", "NODE11", "BLOCK1", "ROBOT1"), other,
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("(route (!move ?robot ?from ?to))\n", r"x\.bindings:1:1: expected a \(domain NAME\) form, found none"),
        ("(domain d)\n", r"x\.bindings:1:1: expected at least one operator binding"),
        ("(domain d)\n\n  (drive (!move ?robot ?from ?to))\n",
         r"x\.bindings:3:3: expected a binding starting with one of domain, route, pickup, putdown, noop, resume, "
         r"found drive"),
        ("(domain d)\n(route (!move ?robot ?from))\n",
         r"x\.bindings:2:1: expected a route to name \?robot \?from \?to; \(!move \?robot \?from\) lacks \?to"),
        ("(domain d)\n(route (move ?robot ?from ?to))\n",
         r"x\.bindings:2:1: expected an operator \(its name starts with '!'\), found move"),
        ("(domain d)\n(route (!move ?robot from ?to))\n",
         r"x\.bindings:2:1: expected the arguments of \(!move \?robot from \?to\) to be variables like \?robot, "
         r"found from"),
        ("(domain d)\n(pickup (!pickup ?robot ?block ?to))\n",
         r"x\.bindings:2:1: \?to has no part in a pickup \(its roles: \?robot \?block \?place\)"),
        ("(domain d)\n(route (!move ?robot ?robot ?to))\n", r"x\.bindings:2:1: expected each variable once"),
        ("(domain d)\n(route (!move ?robot ?from ?to))\n(noop (!move ?robot))\n",
         r"x\.bindings:3:1: !move is bound twice: as a route on line 2 and as a noop here"),
        ("(domain d)\n(route (!move ?robot ?from ?to)\n",
         r"x\.bindings:2:1: expected '\)' to close this form, found the end of the file \(1 left open\)"),
        ("(domain d)\n(route (!move ?robot #.(evil) ?to))\n", r"x\.bindings:2:22: .*'#' reader macros"),
        ("(domain d)\n(route (!move ?robot ?from ?to))\n(resume (unload ?robot ?place) (goto ?robot ?place))\n",
         r"x\.bindings:3:1: expected the task pattern \(unload \?robot \?place\) to name \?block"),
        ("(domain d)\n(route (!move ?robot ?from ?to))\n(resume (unload ?robot ?block)\n  (goto ?robot ?there))\n",
         r"x\.bindings:3:1: \?there in \(goto \?robot \?there\) is not a variable of \(unload \?robot \?block\)"),
        ("(domain d)\n(domain e)\n", r"x\.bindings:2:1: expected one \(domain \.\.\.\) form, found a second"),
    ],
)
def test_bad_binding_files_are_refused_with_file_line_and_column(text: str, message: str) -> None:
    with pytest.raises(BindingFileError, match=message):
        read_bindings(text, "x.bindings")


def test_a_file_for_another_domain_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "haul.bindings"
    path.write_text(HAUL, encoding="utf-8")
    assert load_bindings(path, "HAUL").domain == "HAUL"
    with pytest.raises(BindingFileError, match=r"haul\.bindings:1:1: expected the bindings of domain forklift, "
                                               r"found those of haul"):
        load_bindings(path, "forklift")
    with pytest.raises(BindingFileError, match="expected a readable UTF-8 binding file"):
        load_bindings(tmp_path / "missing.bindings")
