"""The answers kept by several server processes on one port, shared through one SQLite file.

With ``--processes N`` the kernel hands each new connection to any of the
processes (``SO_REUSEPORT``), so a robot that lost its link and asks again
on a new connection may reach another process than the one that planned
its request. Routing by sender cannot help (the kernel chooses by the
connection's addresses, before a line is read), so the answers are shared
instead: every process keeps its own :class:`~workstation.answers.RecentAnswers`
in memory, and also writes each kept answer (its encoded line and the
request's fingerprint) to this store in the work directory; a request a
process has not seen itself is looked up here before it is planned.

Two processes may plan the same request at once (the resend arrived while
the first copy was still being planned elsewhere). The first answer written
wins: :meth:`SharedAnswers.put_first` returns the line already stored when
there is one, and both processes send that line, so every copy of a
request gets the same bytes whichever process planned it.

A store that fails (its file removed, the disk full, locked past the
timeout) is logged and bypassed for that request: the process answers from
its own memory and its own planner, as a single server does, so a robot is
always answered, only a resend on another process may then be planned again.

Writers take turns on a lock file beside the store (``flock``, blocking)
before they write: SQLite's own wait for a busy database sleeps a whole
millisecond or more at a time, and a server's event loop would sleep with
it; a process waiting on the lock is woken as soon as the other's one
statement is done.

The store is a cache, not a record: it runs without fsync (a machine crash
may lose it, and then asking again plans again), and it is bounded by count
and age like the in-memory answers, oldest first.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import sqlite3
import time
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["SharedAnswers", "StoredAnswer", "create_store"]

#: (fingerprint, encoded reply line, when it was answered on the monotonic clock, which Linux shares
#: between processes).
StoredAnswer = tuple[bytes, bytes, float]

_SCHEMA = ("CREATE TABLE IF NOT EXISTS answers (sender TEXT NOT NULL, id TEXT NOT NULL, fp BLOB NOT NULL, "
           "line BLOB NOT NULL, at REAL NOT NULL, PRIMARY KEY (sender, id))")
#: Store an answer unless a live one for the same request is there (see :meth:`SharedAnswers.put_first`).
_PUT_FIRST = ("INSERT INTO answers (sender, id, fp, line, at) VALUES (?, ?, ?, ?, ?) ON CONFLICT (sender, id) "
              "DO UPDATE SET fp = excluded.fp, line = excluded.line, at = excluded.at "
              "WHERE answers.fp != excluded.fp OR answers.at < ?")
log = logging.getLogger(__name__)
#: Trim the store once every this many answers written by one process.
_TRIM_EVERY = 256


def _connect(path: Path) -> sqlite3.Connection:
    db = sqlite3.connect(path, timeout=5.0, isolation_level=None, check_same_thread=False)
    db.execute("PRAGMA synchronous=OFF")
    db.execute("PRAGMA busy_timeout=5000")
    return db


def create_store(path: Path) -> None:
    """Make the store's file and table (the supervisor does, before any server process starts)."""
    db = _connect(path)
    try:
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(_SCHEMA)
    finally:
        db.close()


class SharedAnswers:
    """One process's handle on the shared store (see the module)."""

    def __init__(self, path: Path, max_answers: int, max_age_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = path
        self.max_answers = max_answers
        self.max_age_s = max_age_s
        self.clock = clock
        self._db = _connect(path)
        self._db.execute(_SCHEMA)
        self._lock_fd: int | None = None
        with contextlib.suppress(OSError):  # no lock file: SQLite's own locking still keeps the store whole
            self._lock_fd = os.open(f"{path}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        self._written = 0
        #: Answers found here that this process had not made (for STATUS).
        self.found = 0

    def get(self, key: tuple[str, str]) -> StoredAnswer | None:
        """The answer stored for ``key`` and not yet too old, else None (also when the store fails)."""
        try:
            row = self._db.execute("SELECT fp, line, at FROM answers WHERE sender = ? AND id = ?", key).fetchone()
        except sqlite3.Error as exc:
            log.warning("the shared answer store %s could not be read (%s); planning here", self.path, exc)
            return None
        if row is None or row[2] < self.clock() - self.max_age_s:
            return None
        self.found += 1
        return bytes(row[0]), bytes(row[1]), float(row[2])

    def put_first(self, key: tuple[str, str], print_: bytes, line: bytes) -> bytes:
        """Store ``line`` unless an answer for ``key`` is there already; returns the line that is stored.

        When the store fails, ``line`` itself (this process's answer is sent).

        An older answer (past the age limit) or one for a different request
        (another fingerprint: the id was used again after the first was
        forgotten here) is replaced.
        """
        try:
            with self._turn():
                winner = self._put_first(key, print_, line)
        except sqlite3.Error as exc:
            log.warning("the shared answer store %s could not be written (%s); answering from here", self.path, exc)
            return line
        self._written += 1
        if self._written % _TRIM_EVERY == 0:
            with contextlib.suppress(sqlite3.Error), self._turn():
                self.trim()
        return winner

    def _put_first(self, key: tuple[str, str], print_: bytes, line: bytes) -> bytes:
        # One statement, atomic on its own: insert, or replace a row that is too old or for another request;
        # a row that is neither is left alone (another process answered first) and read back.
        now = self.clock()
        written = self._db.execute(_PUT_FIRST, (key[0], key[1], print_, line, now, now - self.max_age_s)).rowcount
        if written:
            return line
        row = self._db.execute("SELECT line FROM answers WHERE sender = ? AND id = ?", key).fetchone()
        return bytes(row[0]) if row is not None else line

    @contextlib.contextmanager
    def _turn(self) -> Iterator[None]:
        """This process's turn to write (see the module); without a lock file, SQLite's locking alone."""
        fd = self._lock_fd
        if fd is None:
            yield
            return
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)

    def trim(self) -> None:
        """Forget answers past the age limit, then the oldest beyond the count."""
        self._db.execute("DELETE FROM answers WHERE at < ?", (self.clock() - self.max_age_s,))
        # Oldest by when first stored (rowid), not by a sort of the whole table while every writer waits.
        self._db.execute("DELETE FROM answers WHERE rowid <= (SELECT max(rowid) FROM answers) - ?",
                         (self.max_answers,))

    def __len__(self) -> int:
        try:
            return int(self._db.execute("SELECT count(*) FROM answers").fetchone()[0])
        except sqlite3.Error:
            return 0

    def close(self) -> None:
        self._db.close()
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
