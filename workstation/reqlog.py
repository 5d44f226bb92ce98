"""The request log: one readable line per answered request, on stderr, via rich.

Example::

    12:31:07 robot1 r1-7 (unload robot1 block1 node11) embedded 4 steps 1.3 ms
    12:31:09 robot2 r2-1 (unload robot2 block9 node11) sbcl-pool FAILURE no-plan 2.0 ms
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from rich.console import Console
from rich.markup import escape

__all__ = ["RequestLog"]


class RequestLog:
    """Writes request lines (and server notices) to ``stream`` (stderr by default)."""

    def __init__(self, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.console = Console(file=stream or sys.stderr, highlight=False, soft_wrap=True)
        self.enabled = enabled

    def notice(self, text: str) -> None:
        if self.enabled:
            self.console.print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {escape(text)}")

    def request(self, *, robot: str, request_id: str, tasks: str, backend: str, steps: int | None,
                elapsed_ms: float, failure: str | None, detail: str = "") -> None:
        if not self.enabled:
            return
        head = (f"[dim]{time.strftime('%H:%M:%S')}[/dim] [bold]{escape(robot)}[/bold] {escape(request_id)} "
                f"{escape(tasks)} [cyan]{escape(backend)}[/cyan]")
        if failure is None:
            self.console.print(f"{head} [green]{steps} steps[/green] {elapsed_ms:.1f} ms")
        else:
            self.console.print(f"{head} [red]FAILURE {escape(failure)}[/red] {elapsed_ms:.1f} ms "
                               f"[dim]{escape(detail[:160])}[/dim]")
