"""The shared answer store's batched writes (issue 25), on real store files and real processes.

- Writes: an answer is written at once when the lock file is free; while
  another holder has it, answers wait without holding up the loop (also
  while the holder keeps it past the next pass), and all that waited go in
  one transaction, each still "first stored wins".
- Over real sockets with ``--processes 2``: many copies of one request sent
  at once on new connections (so to both processes) all get the same bytes;
  and a store that fails under the processes still answers every request.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
import sqlite3
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS, run

import clamr
from workstation import shared_answers, start_workstation_process
from workstation.shared_answers import SharedAnswers, create_store

COPIES = 24


def plan_request(request_id: str) -> clamr.Message:
    return clamr.request_plan(id=request_id, sender="robot1", receiver="workstation", domain="forklift",
                              problem="example", state=FORKLIFT_STATE, tasks=FORKLIFT_TASKS)


@contextlib.contextmanager
def lock_holder(path: Path) -> Iterator[tuple[Callable[[], None], threading.Event]]:
    """Another holder of the store's lock file, as another server process would be.

    Yields ``take`` (takes the lock and starts a thread that lets it go once
    the event is set) and that event. On the way out the event is set, the
    thread joined and the lock file closed, whatever the test did.
    """
    holder = os.open(f"{path}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    release = threading.Event()
    unlocker = threading.Thread(target=lambda: (release.wait(60), fcntl.flock(holder, fcntl.LOCK_UN)))

    def take() -> None:
        fcntl.flock(holder, fcntl.LOCK_EX)  # another process's turn now
        unlocker.start()

    try:
        yield take, release
    finally:
        release.set()
        if unlocker.is_alive():
            unlocker.join(30)
        os.close(holder)


def test_answers_that_waited_for_the_lock_go_in_one_transaction_and_the_first_stored_wins(tmp_path: Path) -> None:
    path = tmp_path / "answers.sqlite"
    create_store(path)
    other, mine = SharedAnswers(path, 100, 600.0), SharedAnswers(path, 100, 600.0)

    async def body(take: Callable[[], None], release: threading.Event) -> None:
        other.put_first(("robot1", "k-1"), b"fp", b"stored first by the other\n")
        assert await mine.put_first_soon(("robot1", "free"), b"fp", b"at once\n") == b"at once\n"
        assert mine.transactions == 1
        take()
        waiting = [asyncio.ensure_future(mine.put_first_soon(("robot1", f"k-{n}"), b"fp", f"mine {n}\n".encode()))
                   for n in range(1, 6)]
        await asyncio.sleep(0)  # one loop pass: every answer has been offered, none written, the loop not held
        assert not any(task.done() for task in waiting)
        assert mine.transactions == 1
        release.set()
        winners = await asyncio.gather(*waiting)
        assert winners == [b"stored first by the other\n", b"mine 2\n", b"mine 3\n", b"mine 4\n", b"mine 5\n"]
        assert mine.transactions == 2 and mine.answers_written == 6
        for n, line in enumerate(winners, start=1):
            found = other.get(("robot1", f"k-{n}"))
            assert found is not None and found[1] == line

    try:
        with lock_holder(path) as (take, release):
            run(body(take, release), 60)
    finally:
        other.close()
        mine.close()


def test_while_another_process_keeps_the_lock_the_loop_goes_on_and_the_batch_waits(tmp_path: Path) -> None:
    """The batch does not wait for the lock with the loop held: other work runs, later answers join the batch."""
    path = tmp_path / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 100, 600.0)

    async def body(take: Callable[[], None], release: threading.Event) -> None:
        take()
        waiting = [asyncio.ensure_future(store.put_first_soon(("robot1", f"w-{n}"), b"fp", f"w {n}\n".encode()))
                   for n in range(3)]
        for _ in range(200):  # loop passes the robots' requests would have had, the lock still held
            await asyncio.sleep(0)
        assert not any(task.done() for task in waiting)
        waiting.append(asyncio.ensure_future(store.put_first_soon(("robot1", "w-3"), b"fp", b"w 3\n")))
        await asyncio.sleep(0)
        assert store.transactions == 0
        release.set()
        assert await asyncio.gather(*waiting) == [b"w 0\n", b"w 1\n", b"w 2\n", b"w 3\n"]
        assert store.transactions == 1 and store.answers_written == 4  # the late one joined the batch
        found = store.get(("robot1", "w-3"))
        assert found is not None and found[1] == b"w 3\n"

    try:
        with lock_holder(path) as (take, release):
            run(body(take, release), 60)
    finally:
        store.close()


def test_a_batch_whose_store_fails_gives_every_answer_its_own_line(tmp_path: Path) -> None:
    path = tmp_path / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 100, 600.0)

    async def body(take: Callable[[], None], release: threading.Event) -> None:
        with sqlite3.connect(path) as admin:
            admin.execute("DROP TABLE answers")  # a real SQLite error for every statement from now on
        assert await store.put_first_soon(("robot1", "a"), b"fp", b"alone\n") == b"alone\n"
        take()
        waiting = [asyncio.ensure_future(store.put_first_soon(("robot1", f"b-{n}"), b"fp", f"own {n}\n".encode()))
                   for n in range(3)]
        await asyncio.sleep(0)
        release.set()
        assert await asyncio.gather(*waiting) == [b"own 0\n", b"own 1\n", b"own 2\n"]
        assert store.get(("robot1", "b-0")) is None

    try:
        with lock_holder(path) as (take, release):
            run(body(take, release), 60)
    finally:
        store.close()


def test_a_batch_whose_lock_is_never_let_go_gives_every_answer_its_own_line(tmp_path: Path,
                                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A holder that keeps the lock (a stopped process) keeps no answer: after its tries the batch goes unstored."""
    monkeypatch.setattr(shared_answers, "_TRIES", 20)  # 20 ms of tries, not the 5 s a server allows
    path = tmp_path / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 100, 600.0)

    async def body(take: Callable[[], None], release: threading.Event) -> None:
        take()
        waiting = [store.put_first_soon(("robot1", f"h-{n}"), b"fp", f"own {n}\n".encode()) for n in range(3)]
        assert await asyncio.gather(*waiting) == [b"own 0\n", b"own 1\n", b"own 2\n"]  # the lock still held
        assert store.transactions == 0
        release.set()
        assert store.get(("robot1", "h-0")) is None
        assert await store.put_first_soon(("robot1", "after"), b"fp", b"stored\n") == b"stored\n"
        assert store.transactions == 1  # the store is used again once the lock is free

    try:
        with lock_holder(path) as (take, release):
            run(body(take, release), 60)
    finally:
        store.close()


def test_a_lock_file_that_fails_leaves_every_write_to_sqlites_own_locking(
        tmp_path: Path, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    """``flock`` refusing the lock file is no lock file: every path still stores its answers, said once."""
    path = tmp_path / "answers.sqlite"
    create_store(path)
    store, other = SharedAnswers(path, 100, 600.0), SharedAnswers(path, 100, 600.0)
    assert store._lock_fd is not None
    os.close(store._lock_fd)
    store._lock_fd = os.open(f"{path}.lock", os.O_PATH)  # a real descriptor flock refuses (EBADF)
    monkeypatch.setattr(shared_answers, "_TRIM_EVERY", 2)  # the trim's path too, after two answers

    async def body() -> None:
        assert await store.put_first_soon(("robot1", "direct"), b"fp", b"direct\n") == b"direct\n"
        assert store.put_first(("robot1", "blocking"), b"fp", b"blocking\n") == b"blocking\n"
        assert await store.put_first_soon(("robot1", "third"), b"fp", b"third\n") == b"third\n"

    try:
        with caplog.at_level("WARNING", logger=shared_answers.__name__):
            run(body(), 60)
        for key, line in (("direct", b"direct\n"), ("blocking", b"blocking\n"), ("third", b"third\n")):
            found = other.get(("robot1", key))
            assert found is not None and found[1] == line, (key, found)
        warnings = [r.getMessage() for r in caplog.records if "lock file" in r.getMessage()]
        assert len(warnings) == 1 and "SQLite's own locking" in warnings[0], warnings
    finally:
        store.close()
        other.close()


async def _ask(port: int, request: bytes) -> tuple[bytes, int]:
    """Send ``request`` on a new connection; its INFORM line and the process that answered (STATUS)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        writer.write(request)
        await writer.drain()
        while (line := await reader.readline()).startswith(b"(ACK-LEDGE "):
            pass
        assert line, "the workstation closed the connection"
        writer.write(clamr.encode(clamr.query_status(id="st", sender="tester")))
        await writer.drain()
        status = clamr.decode(await reader.readline())
        assert isinstance(status, clamr.Message) and isinstance(status.param("process"), int)
        return line, int(status.param("process"))  # type: ignore[arg-type]
    finally:
        writer.close()


def test_many_copies_of_one_request_at_once_on_both_processes_get_the_same_bytes() -> None:
    """COPIES connections send the same request at the same moment; the kernel spreads them over both processes.

    (No cap per address: every copy comes from 127.0.0.1, more than the default 16 a process lets in at once.)
    """
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet",
                                    "--max-connections-per-host", "0"]) as ws:

        async def body() -> tuple[list[bytes], set[int]]:
            processes: set[int] = set()
            lines: list[bytes] = []
            for round_ in range(8):  # until both processes have answered copies of one request
                request = clamr.encode(plan_request(f"same-{round_}"))
                answers = await asyncio.gather(*(_ask(ws.port, request) for _ in range(COPIES)))
                round_lines = {line for line, _ in answers}
                assert len(round_lines) == 1, f"expected one reply for every copy, found {len(round_lines)}"
                lines += [line for line, _ in answers]
                round_processes = {process for _, process in answers}
                processes |= round_processes
                if round_processes == {0, 1}:
                    break
            return lines, processes

        lines, processes = run(body(), 180)
        assert processes == {0, 1}
        reply = clamr.decode(lines[-1])
        assert isinstance(reply, clamr.Message) and reply.param("steps") == 4


def test_a_store_that_fails_under_two_processes_still_answers_every_request(tmp_path: Path) -> None:
    """The store's table dropped while both processes run: every request is planned and answered, and a
    resend that reaches the process which answered it gets the same bytes from that process's memory."""
    workdir = tmp_path / "work"
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet",
                                    "--workdir", str(workdir)]) as ws:
        with sqlite3.connect(workdir / "answers.sqlite") as admin:
            admin.execute("DROP TABLE answers")

        async def body() -> None:
            first, planned_by = await _ask(ws.port, clamr.encode(plan_request("gone-1")))
            for line in (first, (await _ask(ws.port, clamr.encode(plan_request("gone-2"))))[0]):
                reply = clamr.decode(line)
                assert isinstance(reply, clamr.Message) and reply.param("steps") == 4
            for _ in range(200):  # new connections until one reaches the process that planned it
                again, process = await _ask(ws.port, clamr.encode(plan_request("gone-1")))
                assert clamr.decode(again).param("steps") == 4  # type: ignore[union-attr]
                if process == planned_by:
                    assert again == first
                    return
            raise AssertionError(f"no new connection reached process {planned_by} in 200")

        run(body(), 180)
        assert "could not be" in ws.stderr_text()


def test_a_trim_forgets_the_answers_too_old_and_keeps_the_rest(tmp_path: Path) -> None:
    """Age first (among the oldest rows), then count: what is left is what a resend may still be given."""
    path = tmp_path / "answers.sqlite"
    create_store(path)
    now = [0.0]
    store = SharedAnswers(path, 50, 600.0, clock=lambda: now[0])
    try:
        for n in range(30):
            store.put_first(("robot1", f"old-{n}"), b"fp", b"old\n")
        now[0] = 400.0
        for n in range(10):
            store.put_first(("robot1", f"new-{n}"), b"fp", b"new\n")
        now[0] = 700.0  # the first 30 are past the 600 s limit, the other 10 are not
        store.trim()
        assert len(store) == 10
        assert store.get(("robot1", "old-0")) is None
        found = store.get(("robot1", "new-9"))
        assert found is not None and found[1] == b"new\n"
        for n in range(60):
            store.put_first(("robot1", f"more-{n}"), b"fp", b"more\n")
        store.trim()
        assert len(store) == 50  # the count bound: the oldest go
        assert store.get(("robot1", "new-0")) is None and store.get(("robot1", "more-59")) is not None
    finally:
        store.close()
