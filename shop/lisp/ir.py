"""The compiler's intermediate form: Lisp after macro expansion and scoping.

The analyzer (:mod:`.analyzer`) turns forms into these nodes, resolving
every variable to a :class:`Var` (lexical) or a global name, and every
``return-from`` to its :class:`BlockInfo`; the code generator
(:mod:`.codegen`) turns them into Python.  ``pos`` is where the form came
from, for error messages.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from .errors import Where

__all__ = [
    "Var", "FnInfo", "BlockInfo", "Node", "Const", "Ref", "GRef", "Splice", "SpliceData", "Setq", "GSetq", "If",
    "Progn", "Let", "Lambda", "Call", "LCall", "FCall", "FRef", "Block", "ReturnFrom", "Loop", "RangeDriver",
    "ListDriver", "VectorDriver", "HashDriver", "RepeatDriver", "EqualsDriver", "Driver", "BreakIf", "Collect",
    "Do", "UnwindProtect", "Catch", "Throw", "MVBind", "MVList", "Values", "Labels", "HandlerCase", "And", "Or",
    "Defun", "children",
]


class Var:
    """A lexical binding: a variable, a local function, or a block's tag."""

    __slots__ = ("name", "fn", "captured", "assigned", "py", "kind")

    def __init__(self, name: Any, fn: FnInfo, py: str, kind: str = "var") -> None:
        self.name = name
        self.fn = fn
        self.py = py
        self.kind = kind
        self.captured = False
        self.assigned = False

    @property
    def boxed(self) -> bool:
        """Captured by a closure and assigned: lives in a one-element list."""
        return self.captured and self.assigned

    def __repr__(self) -> str:
        return f"Var({self.name}:{self.py})"


class FnInfo:
    """A Python function being built: its free variables and loop nesting."""

    __slots__ = ("parent", "free", "loop_depth", "name")

    def __init__(self, parent: FnInfo | None, name: str) -> None:
        self.parent = parent
        self.free: list[Var] = []
        self.loop_depth = 0
        self.name = name


class BlockInfo:
    """A ``block`` and how its ``return-from`` forms leave it."""

    __slots__ = ("name", "fn", "break_depth", "is_function", "tag", "raises", "breaks", "py")

    def __init__(self, name: Any, fn: FnInfo, break_depth: int, is_function: bool, py: str) -> None:
        self.name = name
        self.fn = fn
        self.break_depth = break_depth
        self.is_function = is_function
        self.tag: Var | None = None  # set when some return-from raises
        self.raises = False
        self.breaks = False
        self.py = py  # the variable holding the block's result


@dataclass(eq=False)
class Node:
    pos: tuple[Where, Any] | None = field(default=None, init=False, repr=False)


@dataclass(eq=False)
class Const(Node):
    value: Any


@dataclass(eq=False)
class Ref(Node):
    var: Var


@dataclass(eq=False)
class GRef(Node):
    name: str


@dataclass(eq=False)
class Splice(Node):
    """A SHOP2 variable (?x) of a planner form, evaluated as its bound value is."""

    name: str


@dataclass(eq=False)
class SpliceData(Node):
    """Quoted data holding SHOP2 variables: the bound values put in their place."""

    template: Any


@dataclass(eq=False)
class Setq(Node):
    var: Var
    value: Node


@dataclass(eq=False)
class GSetq(Node):
    name: str
    value: Node


@dataclass(eq=False)
class If(Node):
    test: Node
    then: Node
    else_: Node


@dataclass(eq=False)
class Progn(Node):
    body: list[Node]


@dataclass(eq=False)
class Let(Node):
    """``let``/``let*``: a binding is to a Var, or to a special variable's name."""

    binds: list[tuple[Var | str, Node]]
    body: Node
    sequential: bool


@dataclass(eq=False)
class Lambda(Node):
    fn: FnInfo
    name: str
    req: list[Var]
    opt: list[tuple[Var, Node | None, Var | None]]
    rest: Var | None
    keys: list[tuple[str, Var, Node | None, Var | None]]
    key_rest: bool  # &key present (even with no keys)
    allow_other: bool
    aux: list[tuple[Var, Node]]
    body: Node
    block: BlockInfo | None
    specials: list[tuple[Var, str]] = field(default_factory=list)  # parameters that are special variables


@dataclass(eq=False)
class Call(Node):
    """A call of a global function: a builtin, or a program's (or an override)."""

    name: str
    args: list[Node]
    builtin: bool


@dataclass(eq=False)
class LCall(Node):
    var: Var
    args: list[Node]


@dataclass(eq=False)
class FCall(Node):
    """``funcall`` (or ``apply`` when SPREAD) of a function value."""

    fn: Node
    args: list[Node]
    spread: bool = False


@dataclass(eq=False)
class FRef(Node):
    name: str
    builtin: bool


@dataclass(eq=False)
class Block(Node):
    info: BlockInfo
    body: Node


@dataclass(eq=False)
class ReturnFrom(Node):
    info: BlockInfo
    value: Node
    mode: str  # "return" (the function's own block), "break", "raise"


@dataclass(eq=False)
class RangeDriver:
    var: Var
    start: Node
    end: Node | None
    step: Node
    test: str  # "<", "<=", ">", ">=" (or "" without an end)


@dataclass(eq=False)
class ListDriver:
    var: Var  # the element (or the tail, for ON); patterns are destructured in the body
    items: Node
    on: bool
    by: Node | None
    cursor: Var  # the hidden tail
    rebind: bool = False  # a fresh binding each iteration (dolist), not an assignment (loop)


@dataclass(eq=False)
class VectorDriver:
    var: Var
    vector: Node
    cursor: Var


@dataclass(eq=False)
class HashDriver:
    key: Var | None
    value: Var | None
    table: Node
    cursor: Var


@dataclass(eq=False)
class RepeatDriver:
    count: Node
    cursor: Var


@dataclass(eq=False)
class EqualsDriver:
    var: Var
    init: Node
    then: Node | None


Driver = RangeDriver | ListDriver | VectorDriver | HashDriver | RepeatDriver | EqualsDriver


@dataclass(eq=False)
class BreakIf(Node):
    """Leave the loop (running its epilogue) when TEST is true (false with NEGATE)."""

    test: Node
    negate: bool


@dataclass(eq=False)
class Collect(Node):
    """``loop``'s collect/append/nconc into a list kept with its last cons."""

    head: Var
    tail: Var
    value: Node
    kind: str  # "collect", "append", "nconc"


@dataclass(eq=False)
class Loop(Node):
    block: BlockInfo | None
    inits: list[tuple[Var, Node]]
    drivers: list[tuple[Any, list[Node]]]  # each driver with the nodes that destructure its variable
    body: list[Node]
    epilogue: list[Node]
    result: Node
    first: Var | None  # the first-iteration flag, when drivers after the first need it
    prologue: list[Node] = field(default_factory=list)  # loop's initially forms


@dataclass(eq=False)
class Do(Node):
    """``do``/``do*``: bindings with steps, an end test, result forms, a body."""

    block: BlockInfo
    binds: list[tuple[Var | str, Node, Node | None]]
    sequential: bool
    end: Node
    result: Node
    body: Node


@dataclass(eq=False)
class UnwindProtect(Node):
    form: Node
    cleanup: Node


@dataclass(eq=False)
class Catch(Node):
    tag: Node
    body: Node


@dataclass(eq=False)
class Throw(Node):
    tag: Node
    value: Node


@dataclass(eq=False)
class MVBind(Node):
    vars: list[Var | str]
    form: Node
    body: Node


@dataclass(eq=False)
class MVList(Node):
    form: Node


@dataclass(eq=False)
class Values(Node):
    args: list[Node]


@dataclass(eq=False)
class Labels(Node):
    fns: list[tuple[Var, Lambda]]
    body: Node


@dataclass(eq=False)
class HandlerCase(Node):
    form: Node
    clauses: list[tuple[Any, Var | None, Node]]


@dataclass(eq=False)
class And(Node):
    args: list[Node]


@dataclass(eq=False)
class Or(Node):
    args: list[Node]


@dataclass(eq=False)
class Defun(Node):
    name: str
    fn: Lambda


def children(node: Any) -> Iterator[Any]:
    """The nodes directly under NODE, or in the (nested) list NODE (for analyses that walk the tree)."""
    out: list[Any] = []
    if isinstance(node, (list, tuple)):
        _collect(node, out)
        return iter(out)
    cls = type(node)
    fields = _FIELDS.get(cls)
    if fields is None:
        fields = _FIELDS[cls] = tuple(n for n in getattr(node, "__dataclass_fields__", ()) if n != "pos")
    for name in fields:
        value = getattr(node, name)
        if isinstance(value, _NODE_TYPES):
            out.append(value)
        elif isinstance(value, (list, tuple)):
            _collect(value, out)
    return iter(out)


def _collect(items: list[Any] | tuple[Any, ...], out: list[Any]) -> None:
    for x in items:
        if isinstance(x, (list, tuple)):
            _collect(x, out)
        elif isinstance(x, _NODE_TYPES):
            out.append(x)


_NODE_TYPES = (Node, RangeDriver, ListDriver, VectorDriver, HashDriver, RepeatDriver, EqualsDriver)
_FIELDS: dict[type, tuple[str, ...]] = {}  # each node class's fields, without its position
