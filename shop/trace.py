"""``--trace``: the search as it goes, one short line per event, in a bounded amount.

SHOP2 traces by kinds of event (``shop-trace :tasks :methods :operators``
and more) and prints whole states and task lists; ours prints one line per
event, each cut to :attr:`Tracer.width` characters and indented by search
depth, and stops after :attr:`Tracer.limit` lines (saying how many it left
out), so a trace of a long search stays something a person can read.
"""

from __future__ import annotations

from typing import TextIO

from .diagnosis import clip
from .errors import ShopUsageError

__all__ = ["Tracer", "TRACE_KINDS", "parse_kinds"]

TRACE_KINDS = ("tasks", "methods", "operators")


def parse_kinds(text: str) -> frozenset[str]:
    """``tasks``, ``methods``, ``operators``, ``all``, or a comma-separated mix."""
    kinds: set[str] = set()
    for word in text.lower().split(","):
        word = word.strip()
        if word == "all":
            kinds.update(TRACE_KINDS)
        elif word in TRACE_KINDS:
            kinds.add(word)
        else:
            raise ShopUsageError(f"expected a trace kind among {', '.join(TRACE_KINDS)} or all, found {word!r}")
    return frozenset(kinds)


class Tracer:
    """Writes trace lines of the chosen KINDS to OUT until LIMIT lines are written."""

    def __init__(self, kinds: frozenset[str], out: TextIO, *, limit: int = 2000, width: int = 160,
                 max_indent: int = 40) -> None:
        self.kinds = kinds
        self.out = out
        self.limit = limit
        self.width = width
        self.max_indent = max_indent
        self.written = 0
        self.left_out = 0

    def wants(self, kind: str) -> bool:
        """Whether an event of KIND would be shown (counting it as left out once the budget is spent),
        so that a caller works out a line's text only when it is shown."""
        if kind not in self.kinds:
            return False
        if self.written >= self.limit:
            self.left_out += 1
            return False
        return True

    def emit(self, depth: int, text: str) -> None:
        if self.written >= self.limit:  # one event may make several lines
            self.left_out += 1
            return
        indent = " " * min(depth, self.max_indent)
        self.out.write(clip(f"{depth:>4} {indent}{text}", self.width) + "\n")
        self.written += 1

    def close(self) -> None:
        if self.left_out:
            self.out.write(f"trace: {self.left_out} more event(s) not shown (limit {self.limit} lines)\n")
        self.out.flush()
