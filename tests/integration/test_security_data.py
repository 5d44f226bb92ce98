"""Data stays data: a value a request sends is never run as Lisp, on every backend (issue 24, items 0 and 1).

SHOP2 evaluates ``call``, ``eval`` and ``assign`` forms, ``:sort-by`` keys
and operator costs after substituting the bound values, and interprets the
conditions of a ``forall`` in an add list; a list from a request that
reached one of them would run. Each test here sends, over a real loopback
socket to a real ``python -m workstation`` process (``embedded``, ``fork``,
``sbcl`` and ``sbcl-pool``; the SBCL ones skip with the reason when SBCL or
SHOP2 is missing), forms that would have an effect anyone can observe if
they ran:

* :func:`program_form` starts ``touch`` on a fresh path through
  ``sb-ext:run-program``, spelled only with symbols, numbers and lists (no
  string, no keyword, no ``#``), so it passes every reader check; the file
  never appears;
* ``(car (quote (5)))`` evaluates to 5, which would turn an error into a
  plan; no plan comes back.

:func:`test_the_program_form_is_live_when_a_problem_file_holds_it_bare` is
the control: the same fact written bare into a problem file and handed to
SHOP2 under SBCL does start the program. docs/security.md lists every test
here in its hostile-input table (:data:`DATA_ROWS`).
"""

from __future__ import annotations

import itertools
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from shared_dirs import SHOP2_HOME

import clamr
from workstation.sbcl_image import SbclSettings, prepare_image, sbcl_available
from workstation.testing import WorkstationProcess, start_workstation_process

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
UMT2 = SHOP2_HOME / "examples" / "UMT2" / "UMT2.lisp"
TOUCH = shutil.which("touch")
_SBCL_OK, _SBCL_WHY = sbcl_available()
_NO_SBCL = pytest.mark.skipif(not _SBCL_OK, reason=f"SBCL backends unavailable: {_SBCL_WHY}")
BACKENDS = [pytest.param("embedded"), pytest.param("fork"),
            pytest.param("sbcl", marks=_NO_SBCL), pytest.param("sbcl-pool", marks=_NO_SBCL)]

#: Row of docs/security.md's hostile-input table -> where it runs (test_security_table checks the table).
DATA_ROWS: dict[str, str] = {
    "fleet-call-over-a-fact": "every backend",
    "fleet-sort-by-over-a-fact": "every backend",
    "fleet-call-over-dist": "every backend",
    "embedded-datum-never-runs": "every backend",
    "declared-list-is-a-constant": "every backend",
    "declared-sort-by-key-is-a-constant": "every backend",
    "task-argument-routes": "every backend",
    "pattern-argument-is-inert": "every backend",
    "sbcl-checks-every-head": "sbcl, sbcl-pool",
    "umt2-task-argument-and-fact": "every backend",
    "program-form-is-live": "sbcl",
    "request-symbols-run-nothing": "sbcl",
}

#: Evaluates to 5: run, it would make a plan where none must be.
FIVE = "(car (quote (5)))"


def _text(value: str) -> str:
    """Lisp that builds the string ``value`` without writing a string: symbols, numbers and lists only."""
    codes = " ".join(str(ord(c)) for c in value)
    return f"(map (quote string) (function code-char) (quote ({codes})))"


def program_form(marker: Path) -> str:
    """``(funcall (intern "RUN-PROGRAM" "SB-EXT") "touch" (list MARKER))`` with no string, keyword or ``#``."""
    assert TOUCH is not None
    return (f"(funcall (intern (symbol-name (quote run-program)) (symbol-name (quote sb-ext))) "
            f"{_text(TOUCH)} (list {_text(str(marker))}))")


def fleet_state(busy: str = "0", arrival: str = "1", dist: str = "5", second_box: bool = False) -> str:
    """One robot, one ramp place (two with ``second_box``), one shelf place: ``(deliver-all)`` has a plan."""
    boxes = "(ramp n3) (blockloc b2 n3) (arrival b2 2) (dist n0 n3 5) (dist n3 n2 5) " if second_box else ""
    return (f"(home robot1 n0) (at robot1 n0) (holding robot1 nothing) (busy robot1 {busy}) (rank robot1 1) "
            f"(ramp n1) (blockloc b1 n1) (arrival b1 {arrival}) (shelf n2) (free n2) (rank n2 1) "
            f"(dist n0 n1 5) (dist n1 n2 {dist}) (dist n2 n0 5) {boxes}").strip()


_ids = itertools.count(1)


def request(rid: str, domain: str, state: str, tasks: str) -> bytes:
    """A REQUEST PLAN line; ``rid`` gets a serial number, as every id on a connection must be fresh."""
    return (f"(REQUEST :sender robot1 :receiver workstation :id {rid}-{next(_ids)} :action PLAN :params "
            f"(:domain {domain} :problem p :state ({state}) :tasks ({tasks})))\n").encode()


class Peer:
    """A robot on a blocking loopback socket; every read has a timeout."""

    def __init__(self, ws: WorkstationProcess) -> None:
        self.sock = socket.create_connection((ws.host, ws.port), timeout=120)
        self.file = self.sock.makefile("rb")

    def ask(self, data: bytes) -> clamr.Message:
        """Send one request; its final answer (past the ACK-LEDGE)."""
        self.sock.sendall(data)
        while True:
            line = self.file.readline()
            assert line, "the workstation dropped the connection"
            message = clamr.decode(line)
            assert isinstance(message, clamr.Message)
            if message.performative is not clamr.Performative.ACK_LEDGE:
                return message

    def close(self) -> None:
        self.file.close()
        self.sock.close()


@pytest.fixture(scope="module", params=BACKENDS)
def ws(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[WorkstationProcess]:
    """A workstation whose domains are the shipped fleet, a copy declaring its numbers structured, and ours."""
    domains = tmp_path_factory.mktemp(f"domains-{request.param}")
    for name in ("forklift.lisp", "fleet.lisp"):
        shutil.copy(ROOT / "shop" / "domains" / name, domains / name)
    fleet = (ROOT / "shop" / "domains" / "fleet.lisp").read_text(encoding="utf-8")
    (domains / "fleet-declared.lisp").write_text(
        ";;; structured-arguments: (busy 2) (arrival 2) (dist 3)\n"
        + fleet.replace("(defdomain fleet (", "(defdomain fleet-declared ("), encoding="utf-8")
    shutil.copy(DATA / "datatrap.lisp", domains / "datatrap.lisp")
    if UMT2.is_file():
        # Read with the CLI's leniency: UMT2's call of !!do-nothing, which it never defines, is a warning.
        shutil.copy(UMT2, domains / "UMT2.lisp")
    with start_workstation_process(["--planner", request.param, "--domains", str(domains), "--quiet",
                                    "--rate", "1000", "--burst", "1000"]) as process:
        yield process


@pytest.fixture
def backend(request: pytest.FixtureRequest) -> str:
    """The backend the module's workstation runs."""
    return str(request.node.callspec.params["ws"])


@pytest.fixture
def peer(ws: WorkstationProcess) -> Iterator[Peer]:
    p = Peer(ws)
    yield p
    p.close()
    assert ws.process.poll() is None, f"the workstation died: {ws.stderr_text()[-2000:]}"


@pytest.fixture
def marker(tmp_path: Path) -> Iterator[Path]:
    if TOUCH is None:
        pytest.skip("no touch program on PATH: the program form needs one to start")
    path = tmp_path / "the-program-ran"
    yield path
    assert not path.exists(), "a form from the request started a program on the workstation"


def reason(message: clamr.Message) -> str:
    return str(message.param("reason"))


def refused(message: clamr.Message, code: str, *words: str) -> None:
    """An INFORM FAILURE with ``code`` whose reason holds every one of ``words``.

    ``planner-crashed`` (a Lisp error inside planning) is what ``python -m
    shop`` behind the ``fork`` backend reports as bad input (exit 2), so there
    it arrives as ``bad-request`` with the same reason, as before this rule.
    """
    assert message.is_failure, f"expected INFORM FAILURE :code {code}, found {clamr.encode_text(message)}"
    codes = {code, "bad-request"} if code == "planner-crashed" and str(message.param("backend")) == "fork" else {code}
    assert str(message.param("code")) in codes, clamr.encode_text(message)
    for word in words:
        assert word in reason(message), f"expected {word!r} in the reason, found {reason(message)!r}"


# ----------------------------------------------------------------- atoms only where a domain declares nothing


@pytest.mark.parametrize("row, state, words", [
    ("fleet-call-over-a-fact", "busy", ("argument 2 of state fact 4 (busy robot1 (funcall",
                                        "domain fleet declares no structured argument of busy")),
    ("fleet-sort-by-over-a-fact", "arrival", ("argument 2 of state fact 8 (arrival b1 (funcall",
                                              "no structured argument of arrival")),
    ("fleet-call-over-dist", "dist", ("argument 3 of state fact 13 (dist n1 n2 (funcall",
                                      "no structured argument of dist")),
])
def test_a_list_in_a_fact_of_the_shipped_fleet_domain_is_refused_naming_it(
        peer: Peer, marker: Path, row: str, state: str, words: tuple[str, ...]) -> None:
    """The shipped fleet domain hands ``busy`` to ``call +``, ``arrival`` to ``:sort-by``, ``dist`` to ``call +``."""
    answer = peer.ask(request(row, "fleet", fleet_state(**{state: program_form(marker)}), "(deliver-all)"))
    refused(answer, "bad-request", *words, "found the list (funcall")
    assert peer.ask(request("ok", "fleet", fleet_state(), "(deliver-all)")).action == clamr.Symbol("PLAN")


def test_the_embedded_datum_never_runs(peer: Peer) -> None:
    """``(busy robot1 (car (quote abc)))`` once came back as ``car: expected a list``: it ran. Now it is refused."""
    answer = peer.ask(request("d1", "fleet", fleet_state(busy="(car (quote abc))"), "(deliver-all)"))
    refused(answer, "bad-request", "argument 2 of state fact 4 (busy robot1 (car (quote abc)))")
    assert "expected a list" not in reason(answer) and "LispRuntimeError" not in reason(answer)


# ----------------------------------------------------------------- declared structure reaches SHOP2 quoted


@pytest.mark.parametrize("value", ["program", FIVE])
def test_a_declared_list_is_a_constant_and_call_plus_fails_on_it_naming_the_fact(
        peer: Peer, marker: Path, value: str) -> None:
    form = program_form(marker) if value == "program" else value
    answer = peer.ask(request("s1", "fleet-declared", fleet_state(busy=form), "(deliver-all)"))
    # + given a list fails, as it would in any Lisp; run, FIVE would have planned and the program have started.
    refused(answer, "planner-crashed", "as constants, never as Lisp: argument 2 of state fact 4 (busy robot1 (")


@pytest.mark.parametrize("value", ["program", FIVE])
def test_a_declared_sort_by_key_is_a_constant(peer: Peer, marker: Path, value: str) -> None:
    form = program_form(marker) if value == "program" else value
    answer = peer.ask(request("s2", "fleet-declared", fleet_state(arrival=form, second_box=True), "(deliver-all)"))
    refused(answer, "planner-crashed", "argument 2 of state fact 8 (arrival b1 (")


def test_every_route_a_task_argument_takes_keeps_it_a_constant(peer: Peer, marker: Path) -> None:
    """Our small domain (tests/integration/data/datatrap.lisp): call, eval, a cost, a forall condition, a fact."""
    form = program_form(marker)
    for task in (f"(use-call {form})", f"(use-call {FIVE})"):
        refused(peer.ask(request("r1", "datatrap", "(x)", task)), "planner-crashed", "argument 1 of task 1 (use-call (")
    refused(peer.ask(request("r2", "datatrap", f"(held {form})", "(use-fact)")), "planner-crashed",
            "argument 1 of state fact 1 (held (funcall")
    refused(peer.ask(request("r3", "datatrap", f"(score i1 {form}) (score i2 3)", "(use-sort)")), "planner-crashed",
            "argument 2 of state fact 1 (score i1 (funcall")
    # eval of a quoted list is the list (true); a cost that is no number counts 1; a forall condition that is
    # a quoted list is one literal with the predicate QUOTE, which no fact matches. None of them runs.
    for rid, task, step in (("r4", f"(use-eval {form})", "!note"), ("r5", f"(use-cost {form})", "!pay"),
                            ("r6", f"(use-forall ((eval {form})))", "!mark-all")):
        answer = peer.ask(request(rid, "datatrap", "(x)", task))
        steps = clamr.plan_steps(answer)
        assert steps is not None and [str(s[0]).lower() for s in steps] == [step], clamr.encode_text(answer)
        if step != "!note":  # the step gives the list back as the robot sent it, without the quote
            sent = steps[0][1]
            assert isinstance(sent, tuple), clamr.encode_text(answer)
            head = sent[0][0] if step == "!mark-all" and isinstance(sent[0], tuple) else sent[0]
            assert str(head).lower() == ("eval" if step == "!mark-all" else "funcall"), clamr.encode_text(answer)
    refused(peer.ask(request("r7", "datatrap", "(x)", f"(use-atom {form})")), "bad-request",
            "argument 1 of task 1 (use-atom (funcall", "no structured argument of use-atom")


def test_a_pattern_argument_is_taken_apart_by_unification_and_never_starts_with_an_operator(
        peer: Peer, marker: Path) -> None:
    """``pattern-arguments`` (for domains such as SHOP2's depots): the list goes as sent, and must be inert."""
    answer = peer.ask(request("p1", "datatrap", "(x)", "(use-pattern ((on a b) (on c d)))"))
    assert clamr.plan_steps(answer) == [("!NOTE", ("ON", "A", "B"))], clamr.encode_text(answer)
    refused(peer.ask(request("p2", "datatrap", "(x)", f"(use-pattern ((on a b) {program_form(marker)}))")),
            "bad-request", "expected argument 1 of task 1 (use-pattern ((on a b) (funcall", "to be data",
            "which starts with funcall, a Lisp operator")


def test_sbcl_checks_every_head_against_its_own_image(backend: str, peer: Peer) -> None:
    """``delete-file`` is not a function of our planner's Lisp, so only SBCL's own check can know it is one."""
    if not backend.startswith("sbcl"):
        pytest.skip("the image check is SBCL's: our planner's Lisp has no delete-file to run")
    refused(peer.ask(request("h1", "datatrap", "(x)", "(probe (delete-file nothing))")), "planner-crashed",
            "expected argument 1 of (probe (delete-file nothing)) to be data, found the list (delete-file nothing), "
            "which starts with delete-file, a Lisp operator")


def test_umt2_refuses_a_list_in_a_task_argument_and_in_a_fact(backend: str, peer: Peer, marker: Path) -> None:
    """SHOP2's own UMT2 domain (``--domains``): ``del-exp-weight`` hands its weight and a fact's to ``call >``."""
    if not UMT2.is_file():
        pytest.skip(f"SHOP2's UMT2 example is not at {UMT2}")
    form = program_form(marker)
    refused(peer.ask(request("m1", "um-translog-2", "(expected v1 r1 5)", f"(del-exp-weight v1 r1 {form})")),
            "bad-request", "argument 3 of task 1 (del-exp-weight v1 r1 (funcall", "domain um-translog-2")
    refused(peer.ask(request("m2", "um-translog-2", f"(expected v1 r1 {form})", "(del-exp-weight v1 r1 3)")),
            "bad-request", "argument 3 of state fact 1 (expected v1 r1 (funcall")


# ----------------------------------------------------------------- the controls: the routes are real


@_NO_SBCL
def test_the_program_form_is_live_when_a_problem_file_holds_it_bare(tmp_path: Path) -> None:
    """Without the workstation's rules, the fleet fact ``(busy robot1 FORM)`` starts the program under SHOP2.

    SHOP2 itself is given the files here (``load`` and ``find-plans``), not our
    driver, which would refuse the problem: it checks every list's head too.
    """
    if TOUCH is None:
        pytest.skip("no touch program on PATH")
    marker = tmp_path / "the-program-ran"
    problem = tmp_path / "bare.lisp"
    problem.write_text(f"(defproblem bare fleet ({fleet_state(busy=program_form(marker))}) ((deliver-all)))\n",
                       encoding="ascii")
    image = prepare_image(SbclSettings())
    argv = image.run_once_command(ROOT / "shop" / "domains" / "fleet.lisp", problem, "bare", "core")
    plain = (f'(let ((*package* (find-package :shop2-user))) (load "{ROOT / "shop" / "domains" / "fleet.lisp"}") '
             f'(load "{problem}") (ignore-errors (shop2:find-plans (intern "BARE" :shop2-user) :verbose 0)))')
    command = argv[:argv.index("--eval")] + ["--eval", plain, "--eval", "(sb-ext:exit)"]
    subprocess.run(command, capture_output=True, timeout=300, cwd=tmp_path, check=False)
    assert marker.exists(), "the control failed: SHOP2 did not run the form, so the tests above prove nothing"


@_NO_SBCL
def test_no_symbol_a_request_may_send_runs_code_when_shop2_evaluates_it() -> None:
    """A request's atoms do reach SHOP2's evaluator (``(call + ?x 1)`` with ?x a symbol reads its value).

    Every symbol the one rule admits that SHOP2-USER can see is checked: none
    is a symbol macro (which would run code) or a variable bound to a value
    that is not a constant; what is left evaluates to a Lisp constant or is unbound.
    """
    probe = """
(let ((found nil))
  (do-symbols (s (find-package :shop2-user))
    (let ((n (symbol-name s)))
      (when (and (plusp (length n)) (<= (length n) 128) (alpha-char-p (char n 0))
                 (every (lambda (c) (and (< (char-code c) 128) (or (alphanumericp c) (member c '(#\\- #\\_))))) n))
        (when (or (nth-value 1 (macroexpand-1 s)) (and (boundp s) (not (constantp s))))
          (push s found)))))
  (format t "~&PROBE ~S~%" found))
"""
    image = prepare_image(SbclSettings())
    argv = image.run_once_command(Path("-"), Path("-"), "-", "core")
    eval_at = argv.index("--eval")
    command = argv[:eval_at] + ["--eval", probe, "--eval", "(sb-ext:exit)"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert "PROBE NIL" in result.stdout, result.stdout[-2000:] + result.stderr[-2000:]
