"""The sandbox: helpers that would create files or run programs are refused, and create nothing.

Every refusal is a :class:`LispSandboxError` naming the file, line, column
and form; refusals seen in the text happen when the file is loaded, before
any of it runs.  Each test that could touch the disk checks the disk.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from lisp_run import form, interpreter, run

from shop.lisp import LispProgram, LispReadError, LispSandboxError


def _lisp_string(path: Path) -> str:
    return '"' + str(path).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _load(text: str) -> LispProgram:
    program = LispProgram()
    program.load_text(text, "helpers.lisp")
    return program


REFUSED_AT_LOAD = [
    ('(defun save (p) (with-open-file (out p :direction :output) (write-line "x" out)))', "WITH-OPEN-FILE"),
    ('(defun save (p) (let ((s (open p :direction :output :if-does-not-exist :create))) (close s)))', "OPEN"),
    ("(defun wipe (p) (delete-file p))", "DELETE-FILE"),
    ('(defun run () (run-program "/bin/touch" (list "x")))', "RUN-PROGRAM"),
    ('(defun more () (load "other.lisp"))', "LOAD"),
    ("(defun ev (x) (eval x))", "EVAL"),
    ("(defun co () (compile nil '(lambda () 1)))", "COMPILE"),
    ('(defun sym () (intern "OPEN"))', "INTERN"),
    ('(defun sym () (find-symbol "OPEN"))', "FIND-SYMBOL"),
    ('(defun rd () (read-from-string "#.(open \\"x\\")"))', "READ-FROM-STRING"),
    ("(defun rd () (read))", "READ"),
    ("(defun pk () (find-package :cl))", "FIND-PACKAGE"),
    ("(defun pk () (in-package :cl-user))", "IN-PACKAGE"),
    ("(defun pk () (setf *package* nil))", "*PACKAGE*"),
    ("(defun rd () (let ((*read-eval* t)) 1))", "*READ-EVAL*"),
    ("(defun hook () (setf (symbol-function 'car) #'cdr))", "(setf symbol-function)"),
    ("(defun st () (set 'x 1))", "SET"),
    ("(defun slow () (sleep 100))", "SLEEP"),
    ("(defun bye () (quit))", "QUIT"),
    ("(defun bye () (exit))", "EXIT"),
    ('(defun req () (require "sb-posix"))', "REQUIRE"),
    ("(defun pv () (progv '(*x*) '(1) *x*))", "PROGV"),
    ("(defun fn () #'delete-file)", "DELETE-FILE"),
    ("(defun fn () (funcall 'delete-file \"x\"))", "DELETE-FILE"),
    ("(defun fn () (apply #'open '(\"x\")))", "OPEN"),
    ("(defun io () *standard-input*)", "*STANDARD-INPUT*"),
]


@pytest.mark.parametrize(("text", "name"), REFUSED_AT_LOAD)
def test_a_refused_operator_is_refused_when_the_file_is_loaded(text: str, name: str) -> None:
    with pytest.raises(LispSandboxError) as info:
        _load("(defparameter *loaded* t)\n" + text)
    err = info.value
    assert err.filename == "helpers.lisp" and err.line == 2 and err.column is not None
    assert name in str(err) and "refused" in str(err)


REFUSED_WHEN_READ = [
    ('(defun run () (sb-ext:run-program "/bin/touch" (list "x")))', "SB-EXT:RUN-PROGRAM"),
    ('(defun run () (uiop:run-program "touch x"))', "UIOP:RUN-PROGRAM"),
    ("(defun dir () sb-ext:*runtime-pathname*)", "SB-EXT:*RUNTIME-PATHNAME*"),
    ("(defun q () (sb-impl::%quit))", "SB-IMPL:%QUIT"),
    ('(defparameter *x* #.(open "x"))', "#."),
    ('(defparameter *p* #p"/etc/passwd")', "#p"),
]


@pytest.mark.parametrize(("text", "name"), REFUSED_WHEN_READ)
def test_system_symbols_and_read_time_evaluation_are_refused_by_the_reader(text: str, name: str) -> None:
    with pytest.raises(LispSandboxError) as info:
        _load("\n" + text)
    assert info.value.line == 2 and name in str(info.value)


def test_a_file_creating_helper_is_refused_and_creates_nothing(tmp_path: Path) -> None:
    target = tmp_path / "created.txt"
    helper = (f"(defparameter *target* {_lisp_string(target)})\n"
              "(defun save-plan (steps)\n"
              "  (with-open-file (out *target* :direction :output :if-does-not-exist :create)\n"
              "    (print steps out)))\n"
              "(save-plan '(a b))\n")
    with pytest.raises(LispSandboxError) as info:
        _load(helper)
    assert (info.value.line, info.value.column) == (3, 3)
    assert not target.exists()


def test_a_program_running_helper_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    target = tmp_path / "touched"
    for call in (f'(sb-ext:run-program "/usr/bin/touch" (list {_lisp_string(target)}))',
                 f'(run-program "/usr/bin/touch" (list {_lisp_string(target)}))',
                 f'(uiop:run-program (list "/usr/bin/touch" {_lisp_string(target)}))'):
        with pytest.raises(LispSandboxError):
            _load(f"(defun go () {call})\n(go)\n")
    assert not target.exists()


def test_a_refused_function_reached_through_a_symbol_at_run_time_is_refused(tmp_path: Path) -> None:
    victim = tmp_path / "keep.txt"
    victim.write_text("still here")
    target = tmp_path / "new.txt"
    run_ = interpreter("(defun call-it (name &rest args) (apply name args))\n"
                       "(defun call-first (names &rest args) (apply (car names) args))\n")
    with pytest.raises(LispSandboxError) as info:
        run_.evaluate(form(f"(call-it 'delete-file {_lisp_string(victim)})"))
    assert "DELETE-FILE is refused" in str(info.value) and info.value.line == 1
    with pytest.raises(LispSandboxError):
        run_.evaluate(form(f"(call-first (list 'open) {_lisp_string(target)} :direction :output)"))
    with pytest.raises(LispSandboxError):
        run_.evaluate(form("(call-it 'run-program \"/usr/bin/touch\" (list \"x\"))"))
    with pytest.raises(LispSandboxError):
        run_.evaluate(form("(coerce '(lambda () (delete-file \"x\")) 'function)"))
    assert victim.read_text() == "still here"
    assert not target.exists()


def test_refused_names_as_data_are_fine() -> None:
    assert run("(list 'open 'delete-file '(eval x) :run-program)") == "(OPEN DELETE-FILE (EVAL X) :RUN-PROGRAM)"
    assert run("(let ((open 1) (load 2)) (+ open load))") == "3"
    assert run("(defun open-door (d) (list 'opened d)) (open-door 'd1)") == "(OPENED D1)"


def test_nothing_of_the_program_text_reaches_the_generated_python(tmp_path: Path) -> None:
    target = tmp_path / "pwned"
    payload = f"__import__('os').system('touch {target}')"
    text = (f'(defun |{payload}| (|{payload}|) (list |{payload}| "{payload}" :|{payload}|))\n'
            f'(defparameter |*{payload}*| "{payload}")\n'
            f'(format nil "{payload} ~a" (|{payload}| |*{payload}*|))\n')
    program = _load(text)
    for chunk in program.chunks.values():
        assert "__import__" not in chunk.source and "system" not in chunk.source
    run_ = program.interpreter()
    value = run_.evaluate(form(f'(|{payload}| 1)'))
    assert value == (1, payload, ":" + payload)
    assert not target.exists()


# what the compiled trees may hold besides the names the generator makes up (a letter, then digits)
_ATTRIBUTES = {"car", "cdr", "lisp_name", "tag", "value", "get", "pop"}
_STATEMENTS = (ast.FunctionDef, ast.Return, ast.Assign, ast.AugAssign, ast.For, ast.While, ast.If, ast.Raise,
               ast.Try, ast.Global, ast.Expr, ast.Pass, ast.Break)


def test_the_compiled_trees_reach_only_the_runtime_and_generated_names() -> None:
    # a program using every family of forms: its trees are what reaches compile
    text = ('(defvar *n* 3)\n'
            '(defun f (x &optional (y 2) &key (z 1) &rest r) (declare (ignorable r))\n'
            '  (let ((*n* (+ x y z)) (acc nil))\n'
            '    (labels ((g (k) (if (zerop k) 0 (+ k (g (1- k))))))\n'
            '      (dolist (e (list 1 2 3)) (push (g e) acc))\n'
            '      (loop for i from 0 below *n* for j in acc collect (cons i j) into out\n'
            '            finally (return (block b (catch :t (unwind-protect (handler-case (car out)\n'
            '                                                              (error () (throw :t out)))\n'
            '                                             (setq acc nil)))))))))\n'
            '(multiple-value-bind (q rem) (floor 7 2) (list q rem (f 1) (funcall #\'f 2) (apply #\'+ 1 \'(2))))\n')
    program = LispProgram()
    program.names.keep_trees = True
    program.load_text(text, "helpers.lisp")
    run_ = program.interpreter()
    runtime = set(run_.ns)
    seen_names = 0
    for chunk in program.chunks.values():
        assert chunk.tree is not None
        for node in ast.walk(chunk.tree):
            if isinstance(node, ast.Name):
                seen_names += 1
                generated = node.id[:1].isalpha() and node.id[1:].rstrip("ab").isdigit()
                assert node.id in runtime or generated or node.id in ("_", "_krest"), node.id
            elif isinstance(node, ast.Constant):
                assert node.value is None or type(node.value) in (int, bool) or (
                    type(node.value) is str and node.value[:1] == "g" and node.value[1:].isdigit()), node.value
            elif isinstance(node, ast.Attribute):
                assert node.attr in _ATTRIBUTES, node.attr
            elif isinstance(node, ast.stmt):
                assert isinstance(node, _STATEMENTS), type(node).__name__
            elif isinstance(node, ast.arg):
                assert node.arg[:1].isalpha() and node.arg[1:].isdigit() or node.arg == "_krest", node.arg
    assert seen_names > 100


def test_the_generated_code_has_no_python_builtins() -> None:
    run_ = interpreter("(defun f () 1)")
    assert run_.ns["__builtins__"] == {}


def test_unreadable_text_is_a_read_error_with_its_position() -> None:
    with pytest.raises(LispReadError) as info:
        _load("(defun f ()\n  (list 1 2)")
    assert (info.value.line, info.value.column) == (1, 1)
