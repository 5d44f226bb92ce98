"""Run a Lisp text under our interpreter: every form but the last is the program,
the last is evaluated; its value comes back printed as prin1 prints it."""

from __future__ import annotations

from typing import Any

from shop.lisp import Interpreter, Limits, LispProgram, prin1_to_string, read_program
from shop.lisp.values import from_term


def run(text: str, *, limits: Limits | None = None, trace: list[str] | None = None, **kwargs: Any) -> str:
    source = read_program(text, "test.lisp")
    program = LispProgram()
    program.load_forms(source.forms[:-1], source)
    interp = program.interpreter(limits=limits or Limits.within(60), trace=(trace.append if trace is not None
                                                                            else None), **kwargs)
    return prin1_to_string(from_term(interp.evaluate(source.forms[-1], source=source)))


def interpreter(text: str, **kwargs: Any) -> Interpreter:
    """A run of the program TEXT (all its forms)."""
    program = LispProgram()
    program.load_text(text, "program.lisp")
    return program.interpreter(**kwargs)


def form(text: str) -> Any:
    """The one form of TEXT, read as the planner would hand it over (a term)."""
    (f,) = read_program(text, "form.lisp").forms
    return f
