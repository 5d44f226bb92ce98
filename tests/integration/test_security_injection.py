"""Hostile input over a real loopback socket never reaches the Lisp reader.

A real workstation (``python -m workstation``, started by
:func:`workstation.testing.start_workstation_process`, embedded planner,
problem files kept) is attacked with lines a robot, or anything that can
reach its port, might send: Lisp reader tricks, package-qualified symbols,
strings, keywords, variables, look-alike characters, huge numbers, deep
nesting, path-like names and ids. Every case must

* be answered with ``INFORM FAILURE`` carrying the expected ``:code``
  (never a dropped connection, never a plan),
* leave the connection usable: the paper's request on the same socket still
  gets the paper's four-step plan,
* write no problem file for the bad request, while every file that is
  written holds one ``defproblem`` made only of validated symbols, numbers
  and SHOP2's task keywords.
"""

from __future__ import annotations

import re
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

import clamr
from clamr.symbols import MAX_SYMBOL_CHARS
from workstation.problem import NUMBER_PATTERN, SYMBOL_PATTERN, TASK_KEYWORDS
from workstation.shop2_output import LispString
from workstation.shop2_output import read_forms as read_all
from workstation.testing import WorkstationProcess, start_workstation_process

STATE = "(free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1)"
TASK = "(unload robot1 block1 node11)"
PLAN = [
    ("!move", "robot1", "node1", "node6"),
    ("!pickup", "robot1", "block1"),
    ("!move", "robot1", "node6", "node11"),
    ("!putdown", "robot1", "block1", "node11"),
]
TASK_HEAD = re.compile(r"!{0,2}" + SYMBOL_PATTERN.pattern)
PLAIN_FILE_NAME = re.compile(r"\d{6}(-[a-z0-9_-]{1,40}){0,2}\.lisp\Z")


def request(*, id: str = "x1", sender: str = "robot1", domain: str = "forklift", problem: str = "example",
            state: str = STATE, tasks: str = TASK) -> bytes:
    """One REQUEST PLAN line with any part replaced by raw text."""
    return (f"(REQUEST :sender {sender} :receiver workstation :id {id} :action PLAN :params "
            f"(:domain {domain} :problem {problem} :state ({state}) :tasks ({tasks})))\n").encode()


class Peer:
    """A robot on a blocking loopback socket; every read has a timeout."""

    def __init__(self, ws: WorkstationProcess) -> None:
        self.sock = socket.create_connection((ws.host, ws.port), timeout=60)
        self.file = self.sock.makefile("rb")
        self.seq = 0

    def send(self, line: bytes) -> None:
        self.sock.sendall(line)

    def receive(self) -> clamr.Message:
        line = self.file.readline()
        assert line, "the workstation dropped the connection"
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        return message

    def answer(self) -> clamr.Message:
        """The final answer to one request, skipping its ACK-LEDGE."""
        message = self.receive()
        if message.performative is clamr.Performative.ACK_LEDGE:
            message = self.receive()
        return message

    def still_plans(self) -> None:
        self.seq += 1
        rid = f"ok{self.seq}"
        self.send(request(id=rid))
        answer = self.answer()
        assert str(answer.in_reply_to) == rid
        assert [tuple(str(a).lower() for a in step) for step in clamr.plan_steps(answer) or ()] == PLAN, \
            f"expected the paper's plan on the same connection, found {clamr.encode_text(answer)}"

    def close(self) -> None:
        self.file.close()
        self.sock.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("problems")


@pytest.fixture(scope="module")
def workstation(workdir: Path) -> Iterator[WorkstationProcess]:
    with start_workstation_process(["--workdir", str(workdir), "--keep-files", "--quiet",
                                    "--rate", "1000", "--burst", "1000"]) as ws:
        yield ws


@pytest.fixture
def peer(workstation: WorkstationProcess) -> Iterator[Peer]:
    p = Peer(workstation)
    yield p
    p.close()
    assert workstation.process.poll() is None, f"the workstation died: {workstation.stderr_text()[-2000:]}"


def files_for(workdir: Path, rid: str) -> list[Path]:
    return [p for p in workdir.glob("*.lisp") if p.stem.endswith("-" + rid.lower())]


def assert_only_validated_atoms(path: Path) -> None:
    """The file is one defproblem whose every atom passed the strict patterns."""
    text = path.read_text(encoding="ascii")
    forms = read_all(text, source=str(path))
    assert len(forms) == 1 and isinstance(forms[0], tuple) and len(forms[0]) == 5, text
    head, problem, domain, state, tasks = forms[0]
    assert head == "defproblem"
    assert SYMBOL_PATTERN.match(str(problem)) and SYMBOL_PATTERN.match(str(domain)), text
    assert problem.lower() not in ("nil", "t"), text

    def atoms(value: object) -> Iterator[object]:
        if isinstance(value, tuple):
            for item in value:
                yield from atoms(item)
        else:
            yield value

    for atom in atoms((state, tasks)):
        assert not isinstance(atom, LispString), f"a string reached {path.name}: {atom!r}"
        text_of = str(atom)
        assert (NUMBER_PATTERN.match(text_of) or text_of in TASK_KEYWORDS or TASK_HEAD.match(text_of)), \
            f"{path.name} holds the unvalidated atom {text_of!r}"
    assert "#" not in text and "|" not in text and '"' not in text and "\\" not in text
    assert not re.search(r"[^\x20-\x7e\n]", text), "non-printable or non-ASCII text in the problem file"


def attack(peer: Peer, workdir: Path, line: bytes, rid: str, code: str) -> clamr.Message:
    """Send ``line``; expect one FAILURE with ``code``; the connection must still plan."""
    peer.send(line)
    answer = peer.answer()
    assert answer.is_failure, f"expected INFORM FAILURE, found {clamr.encode_text(answer)}"
    assert str(answer.param("code")) == code, clamr.encode_text(answer)
    assert "found" in str(answer.param("reason")), "the reason must say what was found"
    if answer.in_reply_to is not None:
        assert str(answer.in_reply_to) == rid
    peer.still_plans()
    assert files_for(workdir, rid) == [], f"a problem file was written for the refused request {rid}"
    for path in workdir.glob("*.lisp"):
        assert_only_validated_atoms(path)
    return answer


# --------------------------------------------------------------------------- refused by the CLAMR decoder
# These never become a message: the line is answered as a protocol violation.

DECODER_CASES = {
    "bar-escaped-symbol": request(state=STATE + " (at robot1 a|b)"),
    "bar-quoted-symbol": request(state=STATE + " (at robot1 |node1 x|)"),
    "read-eval": request(tasks="#.(sb-ext:run-program \"/bin/sh\" (list \"-c\" \"touch /tmp/pwned\"))"),
    "read-eval-in-fact": request(state=STATE + " (at robot1 #.(quit))"),
    "read-conditional": request(state=STATE + " (at robot1 #+sbcl node1)"),
    "sharp-quote": request(tasks="(funcall #'run-program)"),
    "package-prefix": request(state=STATE + " (at robot1 foo:bar)"),
    "internal-package-prefix": request(tasks="(cl-user::unload robot1 block1 node11)"),
    "keyword-with-package": request(state=STATE + " (at robot1 :foo:bar)"),
    "quote": request(state=STATE + " (at robot1 'node1)"),
    "backquote-comma": request(tasks="`(unload ,robot1 block1 node11)"),
    "comment": request(state=STATE + " (at robot1 node1;comment"),
    "backslash-escape": request(state=STATE + " (at robot1 no\\de1)"),
    "dotted-pair": request(state=STATE + " (at robot1 . node1)"),
    "cyrillic-look-alike": request(state=STATE + " (at r\u043ebot1 node1)"),
    "fullwidth-look-alike": request(tasks="(\uff55nload robot1 block1 node11)"),
    "arabic-indic-digits": request(state=STATE + " (weight block1 \u0661\u0662)"),
    "zero-width-space": request(state=STATE + " (at robot1\u200b node1)"),
    "huge-integer": request(state=STATE + " (weight block1 " + "9" * 5000 + ")"),
    "infinite-float": request(state=STATE + " (weight block1 1e400)"),
    "path-domain": request(domain="../../etc/passwd"),
    "slash-in-problem-name": request(problem="a/b"),
    "dot-dot-problem-name": request(problem=".."),
    "path-id": request(id="../../etc/passwd"),
    "slash-id": request(id="a/b"),
    "bar-in-sender": request(sender="a|b"),
    "cr-inside-string": request(state=STATE + ' (note "a\rb")'),
    "unterminated-string": request(state=STATE + ' (note "abc)'),
    "invalid-utf8": request(state=STATE + " (at robot1 nodeX)").replace(b"nodeX", b"node\xff"),
    "nul-in-symbol": request(state=STATE + " (at robot1 nodeX)").replace(b"nodeX", b"no\x00de"),
    "nul-in-domain": request(domain="fork\x00lift"),
    "byte-order-mark": b"\xef\xbb\xbf" + request(),
    # One character past the one symbol rule's longest name (clamr.symbols.MAX_SYMBOL_CHARS): the decoder and
    # the workstation share the rule, so the decoder refuses it (it was a validator case when they differed).
    "symbol-too-long": request(state=STATE + " (at robot1 n" + "o" * MAX_SYMBOL_CHARS + ")"),
}


@pytest.mark.parametrize("case", sorted(DECODER_CASES))
def test_reader_tricks_are_refused_before_they_are_a_message(peer: Peer, workdir: Path, case: str) -> None:
    answer = attack(peer, workdir, DECODER_CASES[case], "x1", "bad-request")
    assert answer.in_reply_to is None or str(answer.in_reply_to) == "x1"


def test_a_line_feed_inside_a_string_cannot_smuggle_a_second_request(peer: Peer, workdir: Path) -> None:
    # The LF ends the line: both halves are malformed and each is answered.
    peer.send(request(id="lf1", state=STATE + ' (note "a\n(REQUEST :sender robot1 :id lf2 :action PLAN)")'))
    for _ in range(2):
        answer = peer.answer()
        assert answer.is_failure and str(answer.param("code")) == "bad-request", clamr.encode_text(answer)
    peer.still_plans()
    assert files_for(workdir, "lf1") == files_for(workdir, "lf2") == []


def test_nesting_deeper_than_the_decoder_allows_is_a_limit(peer: Peer, workdir: Path) -> None:
    deep = "(g " * 200 + "x" + ")" * 200
    attack(peer, workdir, request(id="d1", state=STATE + " " + deep), "d1", "limit")


# --------------------------------------------------------------------------- decoded, refused by the validator
# Legal CLAMR, but not a safe SHOP2 problem: ACK-LEDGE, then INFORM FAILURE.

VALIDATOR_CASES = {
    "string-in-fact": request(id="v1", state=STATE + ' (at robot1 "node1")'),
    "string-with-lisp-in-fact": request(id="v2", state=STATE + ' (at robot1 "#.(run-program \\"sh\\")")'),
    "string-in-task": request(id="v3", tasks='(unload robot1 "block1" node11)'),
    "string-task": request(id="v4", tasks='"(unload robot1 block1 node11)"'),
    "string-domain": request(id="v5", domain='"../../etc/passwd"'),
    "string-problem": request(id="v6", problem='"a/b"'),
    "keyword-in-fact": request(id="v7", state=STATE + " (at :robot1 node1)"),
    "keyword-predicate": request(id="v8", state=STATE + " (:eval node1)"),
    "keyword-task": request(id="v9", tasks="(:eval (run-program sh))"),
    "immediate-without-task": request(id="v10", tasks="(:immediate unload robot1 block1 node11)"),
    "task-keyword-in-fact": request(id="v11", state=STATE + " (at robot1 :ordered)"),
    "keyword-domain": request(id="v12", domain=":forklift"),
    "variable-in-task": request(id="v13", tasks="(unload ?robot block1 node11)"),
    "variable-in-fact": request(id="v14", state=STATE + " (at ?x node1)"),
    "operator-symbol-in-fact": request(id="v15", state=STATE + " (at robot1 /)"),
    "operator-problem-name": request(id="v16", problem="/"),
    "bang-predicate": request(id="v17", state=STATE + " (!at robot1 node1)"),
    "number-problem-name": request(id="v18", problem="42"),
    "list-domain": request(id="v19", domain="(forklift)"),
    "list-predicate": request(id="v20", state=STATE + " ((at) robot1)"),
    "list-task-name": request(id="v21", tasks="((unload) robot1)"),
    "atom-as-fact": request(id="v22", state=STATE + " at"),
    "empty-fact": request(id="v23", state=STATE + " ()"),
    "empty-task": request(id="v24", tasks="()"),
    "twenty-digit-integer": request(id="v25", state=STATE + " (weight block1 12345678901234567890)"),
    "huge-float": request(id="v26", state=STATE + " (weight block1 1e300)"),
    "task-without-name": request(id="v28", tasks="(:task)"),
}


@pytest.mark.parametrize("case", sorted(VALIDATOR_CASES))
def test_unsafe_request_contents_are_refused(peer: Peer, workdir: Path, case: str) -> None:
    line = VALIDATOR_CASES[case]
    rid = re.search(rb":id (\S+)", line).group(1).decode()  # type: ignore[union-attr]
    peer.send(line)
    ack = peer.receive()
    assert ack.performative is clamr.Performative.ACK_LEDGE and str(ack.in_reply_to) == rid
    # Re-send-free check: the FAILURE for this id comes next, then the connection still plans.
    answer = peer.receive()
    assert answer.is_failure and str(answer.in_reply_to) == rid, clamr.encode_text(answer)
    assert str(answer.param("code")) == "bad-request", clamr.encode_text(answer)
    assert "found" in str(answer.param("reason")), "the reason must say what was found"
    peer.still_plans()
    assert files_for(workdir, rid) == []
    for path in workdir.glob("*.lisp"):
        assert_only_validated_atoms(path)


@pytest.mark.parametrize("depth", [9, 30])
def test_deeply_nested_facts_are_a_limit(peer: Peer, workdir: Path, depth: int) -> None:
    fact = "(g " * depth + "x" + ")" * depth
    attack(peer, workdir, request(id=f"deep{depth}", state=STATE + " " + fact), f"deep{depth}", "limit")


@pytest.mark.parametrize("params", ["nil", "(:state nil :tasks nil)", f"(:domain forklift :state nil :tasks ({TASK}))",
                                    f"(:domain forklift :state ({STATE}) :tasks nil)",
                                    f"(:domain nil :tasks ({TASK}))"])
def test_nil_where_a_list_or_name_is_expected_is_refused(peer: Peer, workdir: Path, params: str) -> None:
    line = f"(REQUEST :sender robot1 :id nil1 :action PLAN :params {params})\n".encode()
    answer = attack(peer, workdir, line, "nil1", "bad-request")
    assert str(answer.in_reply_to) == "nil1"


@pytest.mark.parametrize("where", ["problem", "predicate", "task", "t-task", "t-problem"])
def test_lisp_constants_are_not_accepted_as_names(peer: Peer, workdir: Path, where: str) -> None:
    rid = f"const-{where}"
    line = {
        "problem": request(id=rid, problem="nil"),
        "t-problem": request(id=rid, problem="t"),
        "predicate": request(id=rid, state=STATE + " (nil robot1)"),
        "task": request(id=rid, tasks="(nil)"),
        "t-task": request(id=rid, tasks="(t)"),
    }[where]
    attack(peer, workdir, line, rid, "bad-request")


# --------------------------------------------------------------------------- legal but odd: planned, safely named

@pytest.mark.parametrize("sender, rid", [("robot1", "!!x"), ("/", "-"), ("robot1", "-5"), ("robot1", "?q"),
                                         ("robot1", "a" * 128), ("NIL", "T"), ("robot1", "ABC_def-9")])
def test_odd_ids_and_senders_still_get_a_plan_and_a_plain_file_name(peer: Peer, workdir: Path, sender: str,
                                                                    rid: str) -> None:
    before = set(workdir.iterdir())
    peer.send(request(id=rid, sender=sender))
    answer = peer.answer()
    assert str(answer.in_reply_to) == rid
    assert [tuple(str(a).lower() for a in s) for s in clamr.plan_steps(answer) or ()] == PLAN, clamr.encode_text(answer)
    (new,) = set(workdir.iterdir()) - before
    assert new.parent == workdir and PLAIN_FILE_NAME.match(new.name), new.name
    assert_only_validated_atoms(new)
