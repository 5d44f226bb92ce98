"""StderrTail.close lets the caller's own cancellation through (issue 23 item 6)."""

from __future__ import annotations

import asyncio

import pytest

from workstation.backends.processes import StderrTail


def test_close_ends_a_drain_that_is_reading_and_keeps_what_it_read() -> None:
    async def scenario() -> str:
        reader = asyncio.StreamReader()
        reader.feed_data(b"warning: late\n")
        tail = StderrTail(reader)
        while "late" not in tail.text():
            await asyncio.sleep(0)  # one loop turn: the drain reads what was fed
        await tail.close()  # the drain still waits for more: close cancels it and returns
        assert tail.task.cancelled()
        return tail.text()

    assert asyncio.run(scenario()) == "warning: late\n"


def test_a_caller_cancelled_while_close_waits_is_cancelled() -> None:
    async def scenario() -> None:
        tail = StderrTail(asyncio.StreamReader())
        caught, release = asyncio.Event(), asyncio.Event()

        async def slow_to_stop() -> None:
            try:
                await asyncio.Event().wait()
            except asyncio.CancelledError:
                caught.set()
                await release.wait()  # a drain whose cleanup takes a while
                raise

        tail.task.cancel()
        tail.task = asyncio.ensure_future(slow_to_stop())
        await asyncio.sleep(0)
        closer = asyncio.ensure_future(tail.close())
        await caught.wait()
        closer.cancel()  # the caller itself is cancelled while close() waits
        with pytest.raises(asyncio.CancelledError):
            await closer
        release.set()
        await asyncio.gather(tail.task, return_exceptions=True)

    asyncio.run(scenario())
