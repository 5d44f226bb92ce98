"""The answers kept by several server processes on one port, shared through one SQLite file.

With ``--processes N`` the supervisor hands each new connection to the
process serving the fewest (see ``workstation.supervisor``), so a robot that
lost its link and asks again on a new connection may reach another process
than the one that planned its request. Routing by sender cannot help (the
process is chosen when the connection is accepted, before a line is read),
so the answers are shared instead: every process keeps its own :class:`~workstation.answers.RecentAnswers`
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

What a request costs the store, per process (issue 25):

- **Reads: one indexed ``SELECT`` per request this process has not seen**
  (about 5 us of CPU; one that finds nothing, the usual case, less). A view
  of the store's keys brought up to date once per loop pass was tried and
  measured: it cost as much CPU (the rows added since the last look read
  into Python, this process's own among them) and could miss, for a pass,
  an answer just stored by another process, so it is not used.
- **Writes: one statement per answer, one transaction for all that waited.**
  Writers take turns on a lock file beside the store (``flock``): SQLite's
  own wait for a busy database sleeps a whole millisecond or more at a time,
  and a server's event loop would sleep with it. An answer is written at
  once when the lock is free (:meth:`SharedAnswers.put_first_soon`: no loop
  pass is lost, so a plan made in the server still leaves in one write with
  its ``ACK-LEDGE``). When another process holds it, the answer waits
  without holding up the loop; the other requests of that pass that finish
  meanwhile join it, and at the next pass all of them are written in one
  transaction, each still by the same first-stored-wins statement. That
  pass takes the lock only when it is free: while the other process still
  holds it (preempted mid-write, on a machine whose cores the robots'
  processes share, that is milliseconds), the loop goes on serving and the
  batch tries again a millisecond later (never waiting for the lock with
  the loop held; after 5 s of tries the batch is answered without the
  store, as when the store fails).

The store is a cache, not a record: it runs without fsync (a machine crash
may lose it, and then asking again plans again), and it is bounded by count
and age like the in-memory answers, oldest first.
"""

from __future__ import annotations

import asyncio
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
#: How many of the oldest rows a trim looks at for answers too old (more than a process writes between trims).
_AGE_WINDOW = 4 * _TRIM_EVERY
_ROW_OF = "SELECT fp, line, at FROM answers WHERE sender = ? AND id = ?"
#: While another process holds the lock, the waiting batch tries again this often, the loop serving meanwhile.
_RETRY_S = 0.001
#: After this many tries (5 s and more) the batch is answered without the store, as when the store fails: a
#: holder that never lets go (a stopped process) must not keep the answers, nor the loop, forever.
_TRIES = 5000
Key = tuple[str, str]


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
        #: Whether the lock file's failure has been logged (once per handle).
        self._lock_warned = False
        #: Answers waiting for the lock, in the order they were offered, with who waits for each.
        self._waiting: list[tuple[Key, bytes, bytes, asyncio.Future[bytes]]] = []
        #: The batch's next try while another process holds the lock, and the tries so far.
        self._retry: asyncio.TimerHandle | None = None
        self._tries = 0
        #: Answers found here that this process had not made (for STATUS).
        self.found = 0
        #: For the benchmark and the tests: transactions written, and the answers they held.
        self.transactions = 0
        self.answers_written = 0

    def get(self, key: Key) -> StoredAnswer | None:
        """The answer stored for ``key`` and not yet too old, else None (also when the store fails).

        One indexed ``SELECT`` per request this process has not seen (see the
        module for why not one look per loop pass).
        """
        try:
            row = self._db.execute(_ROW_OF, key).fetchone()
        except sqlite3.Error as exc:
            log.warning("the shared answer store %s could not be read (%s); planning here", self.path, exc)
            return None
        if row is None or row[2] < self.clock() - self.max_age_s:
            return None
        self.found += 1
        return bytes(row[0]), bytes(row[1]), float(row[2])

    def put_first(self, key: Key, print_: bytes, line: bytes) -> bytes:
        """Store ``line`` unless an answer for ``key`` is there already; returns the line that is stored.

        When the store fails, ``line`` itself (this process's answer is sent).
        Waits for the lock file; :meth:`put_first_soon` is the event loop's way.

        An older answer (past the age limit) or one for a different request
        (another fingerprint: the id was used again after the first was
        forgotten here) is replaced.
        """
        try:
            with self._turn():
                winners = self._write([(key, print_, line)])
        except sqlite3.Error as exc:
            log.warning("the shared answer store %s could not be written (%s); answering from here", self.path, exc)
            return line
        self._wrote(1)
        self._trim_now_and_then()
        return winners[0]

    async def put_first_soon(self, key: Key, print_: bytes, line: bytes) -> bytes:
        """:meth:`put_first` for the event loop: at once when the lock is free, else with the next batch.

        With the lock free the answer is written before this returns, without
        a loop pass (the coroutine does not suspend). With another process
        holding it, the answer waits in this process's batch, and the batch is
        written at the next loop pass in one transaction (see the module).
        """
        if not self._waiting and (turn := self._try_turn()) is not False:
            try:
                winners = self._write_now([(key, print_, line)])
            finally:
                if turn:
                    self._end_turn()
            self._trim_now_and_then()
            return winners[0]
        loop = asyncio.get_running_loop()
        waiter: asyncio.Future[bytes] = loop.create_future()
        if not self._waiting:
            loop.call_soon(self._write_waiting)
        self._waiting.append((key, print_, line, waiter))
        return await waiter

    def _write_waiting(self) -> None:
        """Write the batch of answers that waited for the lock, in one transaction.

        The lock is taken only when it is free: while another process holds
        it (perhaps preempted mid-write, for milliseconds on a busy machine),
        the loop goes on serving the other robots and the batch tries again
        a moment later, the answers finished meanwhile joining it. After
        :data:`_TRIES` tries it gives up on the store for this batch (each
        answer its own line, logged), as for a store that fails.
        """
        self._retry = None
        if not any(not item[3].done() for item in self._waiting):
            self._waiting, self._tries = [], 0
            return
        turn = self._try_turn()
        if turn is False and self._tries < _TRIES:
            self._tries += 1
            self._retry = asyncio.get_running_loop().call_later(_RETRY_S, self._write_waiting)
            return
        batch = [item for item in self._waiting if not item[3].done()]  # a cancelled one is not written
        self._waiting, self._tries = [], 0
        if turn is False:  # held all along: a holder that never lets go (a stopped process) keeps nothing
            log.warning("the shared answer store %s could not be written (expected its lock file to be free "
                        "within %d tries, found it held); answering from here", self.path, _TRIES)
            winners = [line for _, _, line, _ in batch]
        else:
            try:
                try:
                    winners = self._write_now([item[:3] for item in batch])
                finally:
                    if turn:
                        self._end_turn()
                self._trim_now_and_then()
            except Exception as exc:  # a callback of the loop: no waiter may be left without its line
                log.warning("the shared answer store %s could not be written (%s); answering from here",
                            self.path, exc)
                winners = [line for _, _, line, _ in batch]
        for (_, _, _, waiter), winner in zip(batch, winners, strict=True):
            if not waiter.done():
                waiter.set_result(winner)

    def _write_now(self, items: list[tuple[Key, bytes, bytes]]) -> list[bytes]:
        """:meth:`_write`, this process's lock already held; on a store error each item's own line."""
        try:
            winners = self._write(items)
        except sqlite3.Error as exc:
            log.warning("the shared answer store %s could not be written (%s); answering from here", self.path, exc)
            return [line for _, _, line in items]
        self._wrote(len(items))
        return winners

    def _write(self, items: list[tuple[Key, bytes, bytes]]) -> list[bytes]:
        """Store each answer unless a live one for its request is there; the lines stored, in order.

        One statement per answer, atomic on its own: insert, or replace a row
        that is too old or for another request; a row that is neither is left
        alone (another process answered first) and read back. Several answers
        go in one transaction.
        """
        db = self._db
        now = self.clock()
        oldest = now - self.max_age_s
        winners = []
        several = len(items) > 1
        if several:
            db.execute("BEGIN IMMEDIATE")
        try:
            for key, print_, line in items:
                if db.execute(_PUT_FIRST, (key[0], key[1], print_, line, now, oldest)).rowcount:
                    winners.append(line)
                    continue
                row = db.execute("SELECT line FROM answers WHERE sender = ? AND id = ?", key).fetchone()
                winners.append(bytes(row[0]) if row is not None else line)
            if several:
                db.execute("COMMIT")
        except BaseException:
            if several:
                with contextlib.suppress(sqlite3.Error):
                    db.execute("ROLLBACK")
            raise
        self.transactions += 1
        return winners

    def _wrote(self, count: int) -> None:
        self._written += count
        self.answers_written += count

    def _trim_now_and_then(self) -> None:
        """Trim once every :data:`_TRIM_EVERY` answers this process wrote (its lock let go before).

        Only when the lock is free: with another process writing, the trim
        waits for the next answer rather than holding up this loop.
        """
        if self._written < _TRIM_EVERY:
            return
        turn = self._try_turn()
        if turn is False:
            return
        self._written = 0
        try:
            with contextlib.suppress(sqlite3.Error):
                self.trim()
        finally:
            if turn:
                self._end_turn()

    def _try_turn(self) -> bool | None:
        """Take the lock file if it is free: True taken, False held by another, None no lock file.

        A lock file that fails (``flock`` refusing it) counts as none, for this write: SQLite's own
        locking still keeps the store whole, and the answer is still written and sent.
        """
        fd = self._lock_fd
        if fd is None:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        except OSError as exc:
            self._lock_failed(exc)
            return None
        return True

    def _lock_failed(self, exc: OSError) -> None:
        """Say once that the lock file fails (every write after it would say the same)."""
        if not self._lock_warned:
            self._lock_warned = True
            log.warning("the shared answer store's lock file %s.lock failed (%s); writing with SQLite's own "
                        "locking alone", self.path, exc)

    def _end_turn(self) -> None:
        """Let the lock file go (call it only after :meth:`_try_turn` said True)."""
        if self._lock_fd is not None:
            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            except OSError as exc:  # closing the file lets it go in the end; the store is whole either way
                self._lock_failed(exc)

    @contextlib.contextmanager
    def _turn(self) -> Iterator[None]:
        """This process's turn to write (see the module); without a lock file, SQLite's locking alone."""
        fd = self._lock_fd
        if fd is None:
            yield
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as exc:
            self._lock_failed(exc)
            yield
            return
        try:
            yield
        finally:
            self._end_turn()

    def trim(self) -> None:
        """Forget answers past the age limit, then the oldest beyond the count.

        Too old are looked for among the oldest rows only (by rowid, the
        order they were first stored in; a row stored again later keeps its
        place with a newer time): a scan of the whole table, about 3 ms at
        10,000 answers with every writer waiting, is not needed, since a row
        too old is never answered from anyway (:meth:`get`), and the count
        bound below holds the size.
        """
        self._db.execute("DELETE FROM answers WHERE rowid <= (SELECT min(rowid) FROM answers) + ? AND at < ?",
                         (_AGE_WINDOW, self.clock() - self.max_age_s))
        # Oldest by when first stored (rowid), not by a sort of the whole table while every writer waits.
        self._db.execute("DELETE FROM answers WHERE rowid <= (SELECT max(rowid) FROM answers) - ?",
                         (self.max_answers,))

    def __len__(self) -> int:
        try:
            return int(self._db.execute("SELECT count(*) FROM answers").fetchone()[0])
        except sqlite3.Error:
            return 0

    def close(self) -> None:
        if self._retry is not None:
            self._retry.cancel()
            self._retry = None
        for _, _, line, waiter in self._waiting:
            if not waiter.done():
                waiter.set_result(line)
        self._waiting = []
        self._db.close()
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
