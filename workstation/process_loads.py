"""The load file of ``--processes``: how many connections each server process was handed, and has ended.

The supervisor hands every new robot connection to the server process
serving the fewest (see :mod:`workstation.supervisor`). It knows what it
has sent to each; what it cannot see is which of those connections have
ended. Each process says so here: one slot per process in a small file in
the supervisor's work directory, mapped into memory by the supervisor and
by every process, two 8-byte words a slot (connections handed to it so
far, connections of those ended so far). Each word has one writer, the
process of its slot, and only grows, so nobody takes a lock and nothing
is sent: a process's load is what the supervisor has sent it minus what
it has ended. The words are aligned and written whole.
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

from workstation.errors import SetupError

__all__ = ["ProcessLoads"]

_WORDS_PER_SLOT = 2
_WORD_BYTES = 8


class ProcessLoads:
    """The file mapped: :meth:`write` a slot (its process), read :meth:`ended` (the supervisor)."""

    def __init__(self, path: Path) -> None:
        fd = os.open(path, os.O_RDWR)
        try:
            size = os.fstat(fd).st_size
            if size == 0 or size % (_WORDS_PER_SLOT * _WORD_BYTES):
                raise SetupError(f"expected a process load file of whole slots of {_WORDS_PER_SLOT * _WORD_BYTES} "
                                 f"bytes, found {size} bytes in {path}")
            self._map = mmap.mmap(fd, size)
        finally:
            os.close(fd)
        self._words = memoryview(self._map).cast("Q")
        self.path = path

    @classmethod
    def create(cls, path: Path, count: int) -> ProcessLoads:
        """A new file of ``count`` empty slots (replacing one left by an earlier run), mapped."""
        path.write_bytes(bytes(count * _WORDS_PER_SLOT * _WORD_BYTES))
        return cls(path)

    @property
    def count(self) -> int:
        return len(self._words) // _WORDS_PER_SLOT

    def check(self, index: int) -> None:
        """SetupError unless ``index`` has a slot here."""
        if not 0 <= index < self.count:
            raise SetupError(f"expected a process index below {self.count} for {self.path}, found {index}")

    def write(self, index: int, handed: int, ended: int) -> None:
        """Process ``index``'s own counts (only that process writes its slot)."""
        self._words[index * _WORDS_PER_SLOT] = handed
        self._words[index * _WORDS_PER_SLOT + 1] = ended

    def handed(self, index: int) -> int:
        return int(self._words[index * _WORDS_PER_SLOT])

    def ended(self, index: int) -> int:
        return int(self._words[index * _WORDS_PER_SLOT + 1])

    def close(self) -> None:
        self._words.release()
        self._map.close()
