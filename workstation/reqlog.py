"""The request log: one readable line per answered request, on stderr, via rich.

Example::

    12:31:07 robot1 r1-7 (unload robot1 block1 node11) embedded 4 steps 1.3 ms
    12:31:09 robot2 r2-1 (unload robot2 block9 node11) sbcl-pool FAILURE no-plan 2.0 ms
    12:31:12 robot1 r1-7 (unload robot1 block1 node11) embedded answer sent again 0.2 ms

On a terminal the line is coloured by rich; written to a file or a pipe (where
rich would print the same characters without the colours) it is written
directly, which costs a few microseconds instead of rich's rendering. With
logging off nothing is formatted at all.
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
        self.stream = stream or sys.stderr
        self.console = Console(file=self.stream, highlight=False, soft_wrap=True)
        self.enabled = enabled
        self._plain = not self.console.is_terminal

    def _write(self, line: str) -> None:
        try:
            self.stream.write(line + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass  # a closed or broken log stream must not fail a request

    def notice(self, text: str) -> None:
        if not self.enabled:
            return
        if self._plain:
            self._write(f"{time.strftime('%H:%M:%S')} {text}")
        else:
            self.console.print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {escape(text)}")

    def request(self, *, robot: str, request_id: str, tasks: str, backend: str, steps: int | None,
                elapsed_ms: float, failure: str | None, detail: str = "", again: str = "") -> None:
        """One answered request; ``again`` says how a request seen before was answered (no planning)."""
        if not self.enabled:
            return
        if again:
            self.notice(f"{robot} {request_id} {tasks} {backend} {again} {elapsed_ms:.1f} ms")
            return
        if self._plain:
            head = f"{time.strftime('%H:%M:%S')} {robot} {request_id} {tasks} {backend}"
            if failure is None:
                self._write(f"{head} {steps} steps {elapsed_ms:.1f} ms")
            else:
                self._write(f"{head} FAILURE {failure} {elapsed_ms:.1f} ms {detail[:160]}")
            return
        head = (f"[dim]{time.strftime('%H:%M:%S')}[/dim] [bold]{escape(robot)}[/bold] {escape(request_id)} "
                f"{escape(tasks)} [cyan]{escape(backend)}[/cyan]")
        if failure is None:
            self.console.print(f"{head} [green]{steps} steps[/green] {elapsed_ms:.1f} ms")
        else:
            self.console.print(f"{head} [red]FAILURE {escape(failure)}[/red] {elapsed_ms:.1f} ms "
                               f"[dim]{escape(detail[:160])}[/dim]")
