"""Stopping our own tasks without swallowing the caller's cancellation.

``with suppress(BaseException): await task`` after ``task.cancel()`` also
swallows a ``CancelledError`` meant for the task doing the cleanup: a
caller cancelled while it waits would carry on as if nothing happened.
:func:`cancel_and_wait` cancels the tasks and collects what each ended with
(``asyncio.gather(..., return_exceptions=True)``), so only the caller's own
cancellation comes out of it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterable
from typing import Any

__all__ = ["cancel_and_wait"]


async def cancel_and_wait(tasks: Iterable[asyncio.Future[Any] | None]) -> list[BaseException | None]:
    """Cancel ``tasks`` (None entries skipped) and wait for each to end; what each raised, in order.

    The tasks' own ``CancelledError`` or failures are returned, not raised:
    shutting down, nobody is left to report them to.  If the caller is
    cancelled while it waits, that ``CancelledError`` propagates (the tasks
    are cancelled again on the way).
    """
    pending = [t for t in tasks if t is not None]
    for task in pending:
        task.cancel()
    if not pending:
        return []
    ended = await asyncio.gather(*pending, return_exceptions=True)
    return [e if isinstance(e, BaseException) else None for e in ended]
