"""A user's own domain, its operators renamed, runs through a binding file alone (no Python).

Real processes over loopback: a workstation whose registry holds only the
user's domain file, and the robot process given that domain and its
binding file.  The robot drives the paper's job with the renamed plan and
executes exactly Fig. 9's POBs (the no-op step adds none).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from workstation import start_workstation_process

FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT",
        "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]

HAUL_DOMAIN = """\
;;; A user's warehouse domain: the forklift's, every operator renamed, arguments reordered.
(defdomain haul (
  (:operator (!drive ?to ?robot ?from)
    ((at ?robot ?from)) ((at ?robot ?from)) ((at ?robot ?to)))
  (:operator (!lift ?robot ?crate)
    ((at ?robot ?spot) (holding ?robot nothing) (blockloc ?crate ?spot))
    ((holding ?robot nothing) (blockloc ?crate ?spot))
    ((holding ?robot ?crate) (free ?spot)))
  (:operator (!lower ?spot ?crate ?robot)
    ((at ?robot ?spot) (holding ?robot ?crate) (free ?spot))
    ((holding ?robot ?crate) (free ?spot))
    ((holding ?robot nothing) (blockloc ?crate ?spot)))
  (:operator (!beep ?robot ?times) () () ())
  (:method (haul ?robot ?crate ?spot)
    ((blockloc ?crate ?from) (at ?robot ?here))
    ((!beep ?robot twice)
     (!drive ?from ?robot ?here)
     (!lift ?robot ?crate)
     (!drive ?spot ?robot ?from)
     (!lower ?spot ?crate ?robot)))))
"""

HAUL_BINDINGS = """\
; How the haul domain's steps become POBs.
(domain haul)
(route (!drive ?to ?robot ?from))
(pickup (!lift ?robot ?block))
(putdown (!lower ?place ?block ?robot))
(noop (!beep ?robot ?times))
"""


@pytest.fixture(scope="module")
def user_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("haul")
    (folder / "domains").mkdir()
    (folder / "domains" / "haul.lisp").write_text(HAUL_DOMAIN, encoding="utf-8")
    (folder / "haul.bindings").write_text(HAUL_BINDINGS, encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def ws_address(user_files: Path) -> Iterator[str]:
    with start_workstation_process(["--planner", "embedded", "--domains", str(user_files / "domains")]) as proc:
        yield proc.address


def run_robot(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "robot", "--view", "quiet", "--map", "forklift", *args],
                          capture_output=True, text=True, timeout=120, check=False)


def test_the_renamed_domain_drives_fig9(ws_address: str, user_files: Path) -> None:
    done = run_robot("--workstation", ws_address, "--domain", "haul", "--bindings", str(user_files / "haul.bindings"),
                     "--task", "(haul robot1 block1 node11)")
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout
    assert "plan: 5 steps from the workstation" in out
    assert ("(!BEEP ROBOT1 TWICE)\n(!DRIVE NODE6 ROBOT1 NODE1)\n(!LIFT ROBOT1 BLOCK1)\n"
            "(!DRIVE NODE11 ROBOT1 NODE6)\n(!LOWER NODE11 BLOCK1 ROBOT1)") in out
    lines = out.splitlines()
    head = lines.index("POBs executed: 19")
    assert lines[head + 1 : head + 20] == FIG9
    assert "final pose: node11 facing south" in out
    assert "block1: on the place at node11 (shelf1)" in out


def test_a_bad_binding_file_is_refused_before_anything_moves(ws_address: str, tmp_path: Path) -> None:
    bad = tmp_path / "haul.bindings"
    bad.write_text("(domain haul)\n(route (!drive ?to ?robot))\n", encoding="utf-8")
    done = run_robot("--workstation", ws_address, "--domain", "haul", "--bindings", str(bad),
                     "--task", "(haul robot1 block1 node11)")
    assert done.returncode == 2
    assert f"robot: error: {bad}:2:1: expected a route to name ?robot ?from ?to; (!drive ?to ?robot) lacks ?from" \
        in done.stderr
    assert "Traceback" not in done.stderr


def test_a_domain_without_a_binding_file_is_refused(ws_address: str) -> None:
    done = run_robot("--workstation", ws_address, "--domain", "haul", "--task", "(haul robot1 block1 node11)")
    assert done.returncode == 2
    assert "expected a domain with a binding file among ['fleet', 'forklift'], found 'haul'" in done.stderr
    assert "--bindings FILE" in done.stderr
