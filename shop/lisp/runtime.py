"""What one run's compiled code and builtins share: fuel, trace, planner view.

A :class:`Runtime` is made for every run (see :mod:`.interpreter`).  The
compiled code reaches it through its namespace; builtins that need it (to
count allocations, to write the trace, to call a function named by a
symbol, to ask the planner for its state) receive it as their first
argument.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import IO, Any, Protocol

from .errors import LispRuntimeError, LispSandboxError
from .fuel import CONS_BYTES, Fuel
from .values import Cons

__all__ = ["Runtime", "Resolver", "Trace", "PlannerView", "BlockExit", "ThrowExit", "UNSUPPLIED"]


class _Unsupplied:
    """The default of an optional or keyword parameter that was not passed."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "<unsupplied>"


UNSUPPLIED = _Unsupplied()


class BlockExit(Exception):
    """``return-from`` a block of an enclosing function activation."""

    __slots__ = ("tag", "value")

    def __init__(self, tag: object, value: Any) -> None:
        self.tag = tag
        self.value = value


class ThrowExit(Exception):
    """``throw`` to a ``catch`` tag."""

    __slots__ = ("tag", "value")

    def __init__(self, tag: Any, value: Any) -> None:
        self.tag = tag
        self.value = value


class Trace:
    """Where ``format t``, ``print`` and SHOP2's debugging printers write.

    A text stream, a callable taking each piece of text, or None (the text
    is dropped).  It remembers whether the last character was a newline, for
    ``fresh-line`` and ``~&``.  Never part of a plan or a reply.
    """

    def __init__(self, sink: IO[str] | Callable[[str], None] | None = None) -> None:
        self.sink = sink
        self.at_line_start = True

    def write(self, text: str) -> None:
        if not text:
            return
        self.at_line_start = text.endswith("\n")
        sink = self.sink
        if sink is None:
            return
        if callable(sink):
            sink(text)
        else:
            sink.write(text)

    def fresh_line(self) -> None:
        if not self.at_line_start:
            self.write("\n")


@dataclass
class PlannerView:
    """What SHOP2's API functions (``query-current-state`` ...) ask the planner.

    Each is a callable the planner supplies; None where it has none.  Atoms
    are terms (tuples), in SHOP2's order.
    """

    atoms_for: Callable[[str], Iterable[Any]] | None = None
    """The current state's atoms whose predicate is the given symbol."""

    all_atoms: Callable[[], Iterable[Any]] | None = None
    """Every atom of the current state."""

    plan: Callable[[], Iterable[Any]] | None = None
    """The steps of the partial plan so far (operators, in order)."""

    tasks: Callable[[], Any] | None = None
    """The tasks still to be planned."""


class Resolver(Protocol):
    """What a run knows about its symbols (the interpreter answers)."""

    def function(self, name: str) -> Callable[..., Any] | None: ...

    def variable(self, name: str) -> tuple[bool, Any]: ...

    def refused(self, name: str) -> str | None: ...


class Runtime:
    """One run's shared state, reached by compiled code and builtins."""

    __slots__ = ("fuel", "trace", "view", "ns", "functions", "variable", "refused", "gensyms", "check_every",
                 "__weakref__")

    def __init__(self, fuel: Fuel, trace: Trace, view: PlannerView, ns: dict[str, Any], resolver: Resolver) -> None:
        self.fuel = fuel
        self.trace = trace
        self.view = view
        self.ns = ns
        self.functions = resolver.function
        self.variable = resolver.variable
        self.refused = resolver.refused
        self.gensyms = 0
        self.check_every = fuel.limits.check_every

    def tick(self) -> None:
        """Called by compiled code every ``check_every`` steps."""
        self.ns["_s"] = self.check_every
        self.fuel.tick()

    def kons(self, car: Any, cdr: Any) -> Cons:
        self.fuel.cells += 1
        return Cons(car, cdr)

    def charge_cells(self, n: int) -> None:
        fuel = self.fuel
        fuel.cells += n
        if n > 4096 and fuel.cells * CONS_BYTES + fuel.bytes > fuel.limits.memory_bytes:
            fuel.charge(0, f"a list of {n} conses")

    def symbol_value(self, name: str, who: str) -> Any:
        """The value of the global variable NAME (keywords and T are their own)."""
        if name == "T" or name.startswith(":"):
            return name
        found, value = self.variable(name)
        if not found:
            raise LispRuntimeError(f"{who}the variable {name} is unbound", condition_type="UNBOUND-VARIABLE")
        return value

    def function(self, designator: Any, who: str = "funcall") -> Callable[..., Any]:
        """The function a designator names: a function object or a symbol."""
        if callable(designator) and type(designator) is not str:
            return designator  # type: ignore[no-any-return]
        if type(designator) is str:
            fn = self.functions(designator)
            if fn is not None:
                return fn
            why = self.refused(designator)
            if why is not None:
                raise LispSandboxError(f"{who}: {designator} is refused: {why}", form=designator)
            raise LispRuntimeError(f"{who}: the function {designator} is undefined")
        if designator == () and type(designator) is tuple:
            raise LispRuntimeError(f"{who}: the function NIL is undefined")
        from .printer import brief_string

        raise LispRuntimeError(f"{who}: expected a function or a symbol naming one, found "
                               f"{brief_string(designator)}")
