"""Stopping our own tasks: their endings are collected, the caller's own cancellation passes.

The tasks are real asyncio tasks that take their time to clean up (they
wait on an event after being cancelled), so the caller is cancelled while
it is really waiting for them: the moment ``suppress(BaseException)``
used to swallow its cancellation.
"""

from __future__ import annotations

import asyncio

import pytest

from robot.stopping import cancel_and_wait


async def _slow_to_stop(entered: asyncio.Event, release: asyncio.Event) -> None:
    """A task whose cleanup waits for ``release`` once it is cancelled."""
    try:
        await asyncio.Event().wait()
    except asyncio.CancelledError:
        entered.set()
        await release.wait()
        raise


def test_the_tasks_endings_are_collected_not_raised() -> None:
    async def main() -> list[type[BaseException] | None]:
        async def fails() -> None:
            raise ValueError("broken")

        async def done() -> None:
            return None

        failing, finished = asyncio.ensure_future(fails()), asyncio.ensure_future(done())
        await asyncio.wait({failing, finished})
        waiting = asyncio.ensure_future(asyncio.Event().wait())
        ended = await cancel_and_wait([failing, None, finished, waiting])
        assert waiting.cancelled()
        return [type(e) if e is not None else None for e in ended]

    assert asyncio.run(main()) == [ValueError, None, asyncio.CancelledError]


def test_cancelling_the_caller_during_the_cleanup_propagates() -> None:
    async def main() -> None:
        entered, release = asyncio.Event(), asyncio.Event()
        slow = asyncio.ensure_future(_slow_to_stop(entered, release))
        await asyncio.sleep(0)                      # let it start waiting
        after: list[str] = []

        async def caller() -> None:
            await cancel_and_wait([slow])
            after.append("carried on")              # must not run: the caller was cancelled

        closing = asyncio.ensure_future(caller())
        await entered.wait()                        # the cleanup is under way and waiting
        closing.cancel()
        with pytest.raises(asyncio.CancelledError):
            await closing
        assert closing.cancelled() and after == []
        release.set()
        await asyncio.wait({slow})
        assert slow.cancelled()

    asyncio.run(asyncio.wait_for(main(), 10))


def test_an_uncancelled_caller_waits_for_the_cleanup_to_end() -> None:
    async def main() -> None:
        entered, release = asyncio.Event(), asyncio.Event()
        slow = asyncio.ensure_future(_slow_to_stop(entered, release))
        await asyncio.sleep(0)
        closing = asyncio.ensure_future(cancel_and_wait([slow]))
        await entered.wait()
        assert not closing.done()                   # still waiting for the cleanup
        release.set()
        ended = await closing
        assert [type(e) for e in ended] == [asyncio.CancelledError]

    asyncio.run(asyncio.wait_for(main(), 10))
