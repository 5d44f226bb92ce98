"""Errors of the Lisp interpreter, under :class:`shop.errors.ShopEvalError`.

They derive from ``ShopEvalError`` so that code which already reports the
whitelist evaluator's errors (the CLI, the workstation) reports these too.
Each carries where the fault is (file, line, column) when it is known, and
the form, so that a message names what was refused or what failed:

* :class:`LispReadError`: text that is not Lisp (also a ``ShopSyntaxError``);
* :class:`LispProgramError`: Lisp that is not a valid program (a ``let``
  without bindings, ``return-from`` an unknown block, an unsupported form);
* :class:`LispSandboxError`: an operation the sandbox refuses (I/O, running
  programs, ``eval`` of data, package tricks, read-time evaluation);
* :class:`LispRuntimeError`: a Lisp error signalled while running (a type
  error, an unbound variable, an undefined function, a call of ``error``);
* :class:`LispFuelError`: the run used up what it was given, either its time
  (:class:`LispTimeLimit`) or its memory (:class:`LispMemoryLimit`).
"""

from __future__ import annotations

from ..errors import ShopEvalError, ShopSyntaxError

__all__ = [
    "LispError",
    "LispReadError",
    "LispProgramError",
    "LispSandboxError",
    "LispRuntimeError",
    "LispUserError",
    "LispFuelError",
    "LispTimeLimit",
    "LispMemoryLimit",
    "Where",
]

Where = tuple[str, int | None, int | None]
"""(file name, line, column) of a form; line and column may be unknown."""


def _prefix(where: Where | None) -> str:
    if where is None:
        return ""
    name, line, col = where
    text = name
    if line is not None:
        text += f":{line}"
        if col is not None:
            text += f":{col}"
    return text + ": "


class LispError(ShopEvalError):
    """Base class of the interpreter's errors.

    ``reason`` is the message without the position; ``where`` the position
    (or None); ``form`` the printed form at fault (or None).
    """

    def __init__(self, reason: str, where: Where | None = None, form: str | None = None) -> None:
        self.reason = reason
        self.form = form
        self._place(where)
        Exception.__init__(self, self._text())

    def _place(self, where: Where | None) -> None:
        self.where = where
        self.filename: str = where[0] if where else "<string>"
        self.line = where[1] if where else None
        self.column = where[2] if where else None

    def _text(self) -> str:
        text = _prefix(self.where) + self.reason
        if self.form is not None and self.form not in self.reason:
            text += f" in {self.form}"
        return text

    def located(self, where: Where | None, form: str | None = None) -> LispError:
        """Give the error a position (and form) if it has none yet; return it."""
        if self.where is None and where is not None:
            self._place(where)
        if self.form is None and form is not None:
            self.form = form
        self.args = (self._text(),)
        return self


class LispReadError(LispError, ShopSyntaxError):
    """Text that the Lisp reader cannot read (also a :class:`ShopSyntaxError`)."""



class LispProgramError(LispError):
    """A form that reads as Lisp but is not a program the interpreter runs."""


class LispSandboxError(LispError):
    """An operation that the sandbox refuses: I/O, programs, eval of data, packages."""


class LispRuntimeError(LispError):
    """A Lisp error signalled while running (type error, unbound variable, ...).

    ``condition_type`` is the Common Lisp condition type it stands for, which
    the program's ``handler-case`` clauses match.
    """

    condition_type = "ERROR"

    def __init__(self, reason: str, where: Where | None = None, form: str | None = None,
                 condition_type: str | None = None) -> None:
        super().__init__(reason, where, form)
        if condition_type is not None:
            self.condition_type = condition_type


class LispUserError(LispRuntimeError):
    """A call of ``error`` (or a failed ``assert``/``check-type``) in the program."""


class LispFuelError(LispError):
    """The evaluation used up its time or memory (cooperative limits)."""


class LispTimeLimit(LispFuelError):
    """The deadline passed (or the run was cancelled) while Lisp code was running."""


class LispMemoryLimit(LispFuelError):
    """The evaluation allocated more than its memory cap."""
