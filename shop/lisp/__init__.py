"""A sandboxed interpreter for the Common Lisp that SHOP2 domain files use.

Read a program (``defun``, ``defparameter`` ... in helper or domain files)
into a :class:`LispProgram` once; start an :class:`Interpreter` from it for
every planning run (it runs the files' top-level forms afresh); evaluate the
planner's ``call``/``eval``/``assign`` forms with
:meth:`Interpreter.evaluate`, which takes and returns the planner's terms.
The code runs compiled to Python, inside the sandbox (:mod:`.sandbox`) and
within its limits (:mod:`.fuel`).
"""

from __future__ import annotations

from .errors import (
                     LispError,
                     LispFuelError,
                     LispMemoryLimit,
                     LispProgramError,
                     LispReadError,
                     LispRuntimeError,
                     LispSandboxError,
                     LispTimeLimit,
                     LispUserError,
)
from .fuel import Limits
from .interpreter import Interpreter, LispProgram
from .printer import prin1_to_string, princ_to_string
from .reader import read_program
from .runtime import PlannerView
from .values import Character, Cons, HashTable, LispArray, from_term, to_term

__all__ = [
    "LispProgram", "Interpreter", "Limits", "PlannerView", "read_program",
    "LispError", "LispReadError", "LispProgramError", "LispSandboxError", "LispRuntimeError", "LispUserError",
    "LispFuelError", "LispTimeLimit", "LispMemoryLimit",
    "Cons", "Character", "HashTable", "LispArray", "from_term", "to_term", "prin1_to_string", "princ_to_string",
]
