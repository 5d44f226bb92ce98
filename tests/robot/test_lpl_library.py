"""The plan library: keyed lookup, validation, bound, atomic persistence, corruption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

from robot.errors import PlanLibraryError
from robot.lpl import library
from robot.lpl.library import PlanLibrary
from robot.lpl.persist import write_document
from robot.lpl.terms import Atom, Step

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")
STATE = [
    ("FREE", "NODE11"), ("BLOCKLOC", "BLOCK1", "NODE6"), ("HOLDING", "ROBOT1", "NOTHING"), ("AT", "ROBOT1", "NODE1"),
]
PLAN = [
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
]


def starts_at(domain: str, state: Sequence[Atom], tasks: Sequence[Atom], steps: Sequence[Step]) -> bool:
    """A tiny real validator: the first move must start where the robot is."""
    at = next(f[2] for f in state if f[0] == "AT")
    return steps[0][0] != "!MOVE" or steps[0][2] == at


def test_empty_library_misses() -> None:
    lib = PlanLibrary()
    assert lib.lookup("forklift", [TASK], STATE) is None
    assert (lib.hits, lib.misses) == (0, 1)


def test_same_task_in_an_equivalent_state_hits() -> None:
    lib = PlanLibrary()
    lib.store("forklift", [TASK], STATE, PLAN)
    entry = lib.lookup("FORKLIFT", [TASK], list(reversed(STATE)))
    assert entry is not None and list(entry.steps) == PLAN
    assert entry.uses == 1 and lib.hits == 1


def test_a_different_task_misses() -> None:
    lib = PlanLibrary()
    lib.store("forklift", [TASK], STATE, PLAN)
    assert lib.lookup("forklift", [("UNLOAD", "ROBOT1", "BLOCK1", "NODE12")], STATE) is None


def test_validator_rejects_plans_that_no_longer_apply() -> None:
    lib = PlanLibrary(validator=starts_at)
    lib.store("forklift", [TASK], STATE, PLAN)
    moved = [f if f[0] != "AT" else ("AT", "ROBOT1", "NODE2") for f in STATE]
    assert lib.lookup("forklift", [TASK], moved) is None
    assert lib.rejected == 1
    assert lib.lookup("forklift", [TASK], STATE) is not None  # kept for states it fits


def test_another_plan_for_the_same_task_is_tried_when_state_differs() -> None:
    lib = PlanLibrary(validator=starts_at)
    lib.store("forklift", [TASK], STATE, PLAN)
    other_state = [*STATE, ("FREE", "NODE12")]
    entry = lib.lookup("forklift", [TASK], other_state)
    assert entry is not None and list(entry.steps) == PLAN


def test_bounded_least_recently_used_goes_first() -> None:
    lib = PlanLibrary(capacity=2)
    for node in ("NODE11", "NODE12", "NODE13"):
        if node == "NODE13":
            assert lib.lookup("forklift", [("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")], STATE) is not None
        lib.store("forklift", [("UNLOAD", "ROBOT1", "BLOCK1", node)], STATE, PLAN)
    kept = [e.tasks[0][3] for e in lib.entries()]
    assert kept == ["NODE11", "NODE13"]


def test_persists_across_instances(tmp_path: Path) -> None:
    path = tmp_path / "lib.json"
    PlanLibrary(path).store("forklift", [TASK], STATE, PLAN)
    again = PlanLibrary(path)
    assert len(again) == 1 and again.reports == []
    entry = again.lookup("forklift", [TASK], STATE)
    assert entry is not None and list(entry.steps) == PLAN


def test_no_temporary_files_left_behind(tmp_path: Path) -> None:
    lib = PlanLibrary(tmp_path / "lib.json")
    for i in range(5):
        lib.store("forklift", [("UNLOAD", "ROBOT1", "BLOCK1", f"NODE{i}")], STATE, PLAN)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib.json"]


@pytest.mark.parametrize(
    "damage",
    [
        lambda raw: raw[: len(raw) // 2],  # truncated (power cut during a non-atomic write)
        lambda raw: raw.replace(b"NODE6", b"NODE7", 1),  # a flipped byte: checksum mismatch
        lambda raw: b"\xff\xfe garbage",
        lambda raw: json.dumps({"kind": "something-else", "version": 1, "body": []}).encode(),
        lambda raw: raw + b" " * (4 * 1024 * 1024),  # too large for the robot to load
    ],
)
def test_corrupt_file_is_set_aside_and_reported(tmp_path: Path, damage: object) -> None:
    path = tmp_path / "lib.json"
    PlanLibrary(path).store("forklift", [TASK], STATE, PLAN)
    path.write_bytes(damage(path.read_bytes()))  # type: ignore[operator]
    lib = PlanLibrary(path)
    assert len(lib) == 0
    assert len(lib.reports) == 1
    report = lib.reports[0]
    assert "corrupt" in report.message and report.set_aside_as is not None
    assert report.set_aside_as.exists() and not path.exists()
    lib.store("forklift", [TASK], STATE, PLAN)  # and the library works again
    assert PlanLibrary(path).reports == []


def test_an_entry_with_a_field_of_the_wrong_type_is_corrupt(tmp_path: Path) -> None:
    path = tmp_path / "lib.json"
    entry = {"domain": 5, "tasks": [list(TASK)], "state": [list(f) for f in STATE], "steps": [list(s) for s in PLAN]}
    write_document(path, library._KIND, library._VERSION, [entry])  # checksum right, content wrong
    [report] = PlanLibrary(path).reports
    assert "expected a library entry with domain, tasks, state, steps: expected a symbol, found 5" in report.message


def test_a_library_holds_at_least_one_plan() -> None:
    with pytest.raises(PlanLibraryError, match="expected a library capacity of at least 1, found 0"):
        PlanLibrary(capacity=0)


_WRITER = r"""
import sys
from pathlib import Path
from robot.lpl.library import PlanLibrary
lib = PlanLibrary(Path(sys.argv[1]), capacity=64)
i = 0
while True:
    i += 1
    lib.store("forklift", [("UNLOAD", "ROBOT1", "BLOCK1", f"NODE{i}")], [("AT", "ROBOT1", "NODE1")] * 1,
              [("!MOVE", "ROBOT1", "NODE1", f"NODE{i}")] * 50)
    print("stored", i, flush=True)
"""


def test_killing_a_writer_never_leaves_a_corrupt_library(tmp_path: Path) -> None:
    path = tmp_path / "lib.json"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    for attempt in range(6):
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, env=env)
        # Killed once it reports its (attempt + 1)-th store, at whatever point of the next
        # write it has reached by then: every point must leave a readable library.
        assert proc.stdout is not None
        for stored in range(1, attempt + 2):
            assert proc.stdout.readline().split() == [b"stored", str(stored).encode()]
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        lib = PlanLibrary(path, capacity=64)
        assert lib.reports == [], lib.reports[0].message
        assert len(lib) >= 1
