"""Fuel: Lisp code stops at the run's deadline, on its cancel event, and at its memory cap.

No test measures time: each gives a deadline or an event and checks that
the evaluation ends with the typed error (a hang would be the failure).
"""

from __future__ import annotations

import threading

import pytest
from lisp_run import form, interpreter, run

from shop.lisp import Limits, LispMemoryLimit, LispRuntimeError, LispTimeLimit

ENDLESS = [
    "(loop)",
    "(loop (setq *x* 1))",
    "(do () (nil))",
    "(loop for i from 0 do (list i))",
    "(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (length l))",
    "(let ((l (list 1 2))) (setf (cdr (cdr l)) l) (member 3 l))",
    "(let ((l (list 1))) (setf (cdr l) l) (dolist (x l) x))",
    "(labels ((f (n) (when (> n 0) (f (1- n)) (f (1- n))))) (f 100))",
]


@pytest.mark.parametrize("text", ENDLESS)
def test_endless_code_ends_at_the_deadline(text: str) -> None:
    with pytest.raises(LispTimeLimit):
        run("(defvar *x*) " + text, limits=Limits.within(0.3))


def test_endless_recursion_is_a_control_stack_error() -> None:
    with pytest.raises(LispRuntimeError) as info:
        run("(defun f (n) (+ 1 (f (1+ n)))) (f 0)")
    assert "control stack exhausted" in str(info.value)


def test_deep_but_finite_recursion_works() -> None:
    assert run("(defun depth (n) (if (zerop n) 0 (1+ (depth (1- n))))) (depth 3000)") == "3000"


def test_the_cancel_event_stops_a_running_evaluation_in_another_thread() -> None:
    started = threading.Event()
    cancel = threading.Event()
    outcome: list[BaseException] = []

    def sink(text: str) -> None:
        if "started" in text:
            started.set()

    run_ = interpreter("(defun spin () (format t \"started~%\") (loop))", limits=Limits(cancel=cancel), trace=sink)

    def work() -> None:
        try:
            run_.evaluate(form("(spin)"))
        except BaseException as e:  # the outcome is checked in the main thread
            outcome.append(e)

    worker = threading.Thread(target=work)
    worker.start()
    assert started.wait(60)
    cancel.set()
    worker.join(60)
    assert not worker.is_alive()
    assert len(outcome) == 1 and isinstance(outcome[0], LispTimeLimit)
    assert "cancelled" in str(outcome[0])


def test_should_stop_is_asked_while_code_runs() -> None:
    asked = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 3

    with pytest.raises(LispTimeLimit):
        run("(loop)", limits=Limits(should_stop=stop))


HUNGRY = [
    "(make-array 100000000)",
    "(make-array '(20000 20000) :initial-element 0)",
    "(make-list 100000000)",
    "(make-string 100000000)",
    "(make-hash-table :size 1000000000)",
    "(loop collect 1)",
    "(let (l) (loop (push 1 l)))",
    "(let ((s \"ab\")) (loop (setq s (concatenate 'string s s))))",
    "(let ((v (make-array 1 :adjustable t :fill-pointer 0))) (loop (vector-push-extend 0 v)))",
    "(let ((h (make-hash-table))) (dotimes (i 100000000) (setf (gethash i h) i)))",
    "(let ((x 3)) (loop (setq x (* x x))))",
    "(let (l) (loop (setq l (append l (list 1 2 3)))))",
    "(loop for i from 0 collect (format nil \"~a\" i))",
]


@pytest.mark.parametrize("text", HUNGRY)
def test_a_huge_allocation_hits_the_memory_cap(text: str) -> None:
    with pytest.raises(LispMemoryLimit):
        run(text, limits=Limits.within(120, memory_bytes=16 * 1024 * 1024))


def test_the_memory_cap_is_per_evaluation() -> None:
    run_ = interpreter("(defun churn () (length (make-list 100000)))",
                       limits=Limits.within(120, memory_bytes=8 * 1024 * 1024))
    for _ in range(20):  # 20 x 6.4 MB allocated in all, under 8 MB in each
        assert run_.evaluate(form("(churn)")) == 100000
