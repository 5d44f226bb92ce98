"""What the server leaves for the cyclic garbage collector to walk (issue 25).

A full collection walks every tracked object, with the event loop held:
the server process freezes what it holds for good once started, and the
answers kept for resends are tuples the collector stops tracking.
"""

from __future__ import annotations

import gc

from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS, run

import clamr
from workstation.answers import RecentAnswers, fingerprint
from workstation.cli import settle_heap

KEPT = 1000


def _reply(request_id: str) -> clamr.Message:
    request = clamr.request_plan(id=request_id, sender="robot1", receiver="workstation", domain="forklift",
                                 problem="example", state=FORKLIFT_STATE, tasks=FORKLIFT_TASKS)
    return clamr.inform_plan(request, [("!move", "robot1", "node1", "node6")], id=f"ws-{request_id}",
                             sender="workstation", cost=1.0, backend="embedded", elapsed_ms=0.5)


def test_settling_the_heap_freezes_what_the_process_holds_and_leaves_the_collector_on() -> None:
    frozen_before = gc.get_freeze_count()  # another test may have frozen this process's heap already
    alive_now = [[n] for n in range(1000)]
    try:
        settle_heap()
        assert gc.get_freeze_count() >= frozen_before + len(alive_now)  # what is alive now: frozen
        assert gc.isenabled()
        made_after = [[n] for n in range(10)]
        assert all(gc.is_tracked(item) for item in made_after)  # what comes later is collected as before
    finally:
        if frozen_before == 0:
            gc.unfreeze()  # the rest of the test run as it was


def test_kept_answers_leave_nothing_for_the_collector_to_walk() -> None:
    answers = RecentAnswers()

    async def keep_all() -> None:
        for n in range(KEPT):
            claim = answers.claim(("robot1", f"r-{n}"), fingerprint(f"problem {n}"))
            await answers.settle_soon(claim, _reply(f"r-{n}"), keep=True)

    run(keep_all())
    gc.collect()
    before = len(gc.get_objects())
    assert len(answers) == KEPT
    answers.max_answers = 0

    async def expire() -> None:
        answers.claim(("robot1", "expire"), b"fp")  # a claim trims the kept answers to the bound: all go

    run(expire())
    assert len(answers) == 0
    gc.collect()
    # Dropping 1,000 kept answers untracked next to nothing: each was one untracked tuple, not an object.
    assert before - len(gc.get_objects()) < KEPT // 10
    # And a kept answer is still answered, byte for byte.
    kept = RecentAnswers()

    async def keep_one_and_ask_again() -> tuple[bytes, str, bytes]:
        claim = kept.claim(("robot1", "again"), b"fp")
        _, line = await kept.settle_soon(claim, _reply("again"), keep=True)
        again = kept.claim(("robot1", "again"), b"fp")
        return line, again.kind, clamr.encode(again.reply)

    line, kind, sent_again = run(keep_one_and_ask_again())
    assert kind == "answered" and sent_again == line
