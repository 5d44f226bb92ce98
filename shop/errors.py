"""Exception hierarchy of the shop package.

Errors are split by whose fault they are: bad input text (ShopSyntaxError and its
subclass ShopDomainError, both carrying file, line and column), a domain that
asks for a Lisp function we do not run (ShopEvalError), an error SHOP2 itself
would raise while planning (PlanningError), a plan that does not replay
(PlanValidationError), and an argument the API does not take (ShopUsageError).
"No plan" is not an error.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ShopError",
    "ShopSyntaxError",
    "ShopDomainError",
    "ShopEvalError",
    "PlanningError",
    "PlanValidationError",
    "DeadlineReached",
    "ShopUsageError",
]


class ShopError(Exception):
    """Base class of every error raised by the shop package."""


class ShopSyntaxError(ShopError):
    """Input text that is not what the reader expected.

    The message starts with ``file:line:column:`` so that editors and the CLI can
    point at the fault.
    """

    def __init__(
        self,
        message: str,
        filename: str | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.reason = message
        self.filename = filename if filename is not None else "<string>"
        self.line = line
        self.column = column
        where = self.filename
        if line is not None:
            where += f":{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {message}")


class ShopDomainError(ShopSyntaxError):
    """A domain or problem that reads as Lisp but is not valid SHOP2."""


class ShopEvalError(ShopError):
    """A ``call``/``eval`` form that the whitelist cannot evaluate."""


class PlanningError(ShopError):
    """An error during planning that SHOP2 would also stop with."""


class ShopUsageError(ShopError, ValueError):
    """An argument no function of the package accepts (``which="best"``, an offset
    past the end of a text): a caller's mistake, not bad input text.  Also a
    ``ValueError``, as such mistakes are in Python."""


class PlanValidationError(ShopError):
    """A plan step whose operator does not apply in the replayed state."""

    def __init__(self, message: str, index: int, step: Any) -> None:
        self.index = index
        self.step = step
        super().__init__(f"step {index + 1} {step!r}: {message}")


class DeadlineReached(ShopError):
    """The run's deadline passed (or it was cancelled) in the middle of a proof.

    Raised by the prover itself at one of its checks, so it only ever leaves
    the prover's own frames; :meth:`shop.planner.Planner.run` turns it into a
    timed-out result, and no caller of :func:`shop.find_plans` sees it.
    """
