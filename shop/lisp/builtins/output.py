"""Output: ``format``, the printing functions, string streams, SHOP2's printers.

There is no I/O: ``t`` and ``*standard-output*`` (and the other standard
streams) are the run's trace, which never reaches a plan or a reply;
``nil`` makes a string; ``with-output-to-string`` gives a string stream.
SHOP2's debugging functions (``print-current-state`` and the like) write
to the trace too, and ``query-current-state`` asks the planner's view.
"""

from __future__ import annotations

from typing import Any

from ...terms import LispString
from ..errors import LispRuntimeError
from ..printer import prin1_to_string, princ_to_string
from ..runtime import Runtime, Trace
from ..values import NIL, Character, T, from_term, lisp_list
from .common import keywords, type_error
from .formatter import format_to_string
from .registry import builtin

__all__ = ["StringStream", "TraceStream", "write_to"]


class StringStream:
    """The stream of ``with-output-to-string`` / ``make-string-output-stream``."""

    __slots__ = ("parts", "at_line_start")

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.at_line_start = True

    def write(self, text: str) -> None:
        if text:
            self.parts.append(text)
            self.at_line_start = text.endswith("\n")

    def fresh_line(self) -> None:
        if not self.at_line_start:
            self.write("\n")

    def take(self) -> LispString:
        s = LispString("".join(self.parts))
        self.parts = []
        return s

    def __repr__(self) -> str:
        return f"#<STRING-OUTPUT-STREAM {{{id(self):X}}}>"


class TraceStream:
    """``*standard-output*`` and friends: the run's trace as a stream value."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return f"#<SYNONYM-STREAM :SYMBOL {self.name} {{{id(self):X}}}>"


def _sink(rt: Runtime, stream: Any, who: str) -> Trace | StringStream:
    if stream == "T" or type(stream) is TraceStream or (stream == () and type(stream) is tuple):
        return rt.trace
    if type(stream) is StringStream:
        return stream
    raise type_error(who, "an output stream (t, nil, *standard-output* or a string stream)", stream)


def write_to(rt: Runtime, stream: Any, text: str, who: str) -> None:
    sink = _sink(rt, stream, who)
    rt.fuel.charge(len(text), who)
    sink.write(text)


def _tick(rt: Runtime) -> Any:
    return rt.fuel.tick


@builtin("FORMAT", rt=True)
def lisp_format(rt: Runtime, dest: Any, control: Any, *args: Any) -> Any:
    if callable(control) and type(control) is not str:
        raise LispRuntimeError("format: a function as the control string is not supported")
    if type(control) is not LispString:
        raise type_error("format", "a control string", control)
    if dest == () and type(dest) is tuple:
        text = format_to_string(control, list(args), True, _tick(rt))
        rt.fuel.charge(len(text), "format")
        return LispString(text)
    if type(dest) is LispString:
        raise LispRuntimeError("format: a string with a fill pointer as the destination is not supported")
    sink = _sink(rt, dest, "format")
    text = format_to_string(control, list(args), sink.at_line_start, _tick(rt))
    rt.fuel.charge(len(text), "format")
    sink.write(text)
    return NIL


def _stream_arg(stream: Any) -> Any:
    return "T" if stream == () and type(stream) is tuple else stream


@builtin("PRINT", rt=True)
def lisp_print(rt: Runtime, x: Any, stream: Any = NIL) -> Any:
    write_to(rt, _stream_arg(stream), "\n" + prin1_to_string(x, rt.fuel.tick) + " ", "print")
    return x


@builtin("PRIN1", "WRITE", rt=True)
def prin1(rt: Runtime, x: Any, stream: Any = NIL, *kw: Any) -> Any:
    write_to(rt, _stream_arg(stream), prin1_to_string(x, rt.fuel.tick), "prin1")
    return x


@builtin("PRINC", rt=True)
def princ(rt: Runtime, x: Any, stream: Any = NIL) -> Any:
    write_to(rt, _stream_arg(stream), princ_to_string(x, rt.fuel.tick), "princ")
    return x


@builtin("PPRINT", rt=True)
def pprint(rt: Runtime, x: Any, stream: Any = NIL) -> Any:
    write_to(rt, _stream_arg(stream), "\n" + prin1_to_string(x, rt.fuel.tick), "pprint")
    return NIL


@builtin("TERPRI", rt=True)
def terpri(rt: Runtime, stream: Any = NIL) -> Any:
    write_to(rt, _stream_arg(stream), "\n", "terpri")
    return NIL


@builtin("FRESH-LINE", rt=True)
def fresh_line(rt: Runtime, stream: Any = NIL) -> Any:
    sink = _sink(rt, _stream_arg(stream), "fresh-line")
    if sink.at_line_start:
        return NIL
    sink.write("\n")
    return T


def _string_arg(s: Any, who: str) -> str:
    if type(s) is LispString:
        return s
    raise type_error(who, "a string", s)


@builtin("WRITE-STRING", rt=True)
def write_string(rt: Runtime, s: Any, stream: Any = NIL, *kw: Any) -> Any:
    write_to(rt, _stream_arg(stream), _string_arg(s, "write-string"), "write-string")
    return s


@builtin("WRITE-LINE", rt=True)
def write_line(rt: Runtime, s: Any, stream: Any = NIL, *kw: Any) -> Any:
    write_to(rt, _stream_arg(stream), _string_arg(s, "write-line") + "\n", "write-line")
    return s


@builtin("WRITE-CHAR", rt=True)
def write_char(rt: Runtime, c: Any, stream: Any = NIL) -> Any:
    if type(c) is not Character:
        raise type_error("write-char", "a character", c)
    write_to(rt, _stream_arg(stream), c.char, "write-char")
    return c


@builtin("FINISH-OUTPUT", "FORCE-OUTPUT", "CLEAR-OUTPUT")
def finish_output(stream: Any = NIL) -> Any:
    return NIL


@builtin("MAKE-STRING-OUTPUT-STREAM")
def make_string_output_stream(*kw: Any) -> StringStream:
    keywords(kw, (":ELEMENT-TYPE",), "make-string-output-stream")
    return StringStream()


@builtin("GET-OUTPUT-STREAM-STRING")
def get_output_stream_string(s: Any) -> LispString:
    if type(s) is not StringStream:
        raise type_error("get-output-stream-string", "a string output stream", s)
    return s.take()


# -- SHOP2's API for code in call, eval and assign ------------------------------------------

@builtin("QUERY-CURRENT-STATE", rt=True, standard=False)
def query_current_state(rt: Runtime, predicate: Any) -> Any:
    """The current state's atoms whose predicate is PREDICATE, as SHOP2 lists them."""
    view = rt.view
    if view.atoms_for is not None:
        atoms = list(view.atoms_for(predicate))
    elif view.all_atoms is not None:
        atoms = [a for a in view.all_atoms() if type(a) is tuple and a and a[0] == predicate]
    else:
        raise LispRuntimeError("query-current-state: no planner state is available to this evaluation")
    rt.charge_cells(sum(len(a) + 1 if type(a) is tuple else 1 for a in atoms))
    return lisp_list([from_term(a) for a in atoms])


def _state_atoms(rt: Runtime, who: str) -> list[Any]:
    if rt.view.all_atoms is None:
        raise LispRuntimeError(f"{who}: no planner state is available to this evaluation")
    return [from_term(a) for a in rt.view.all_atoms()]


@builtin("PRINT-CURRENT-STATE", rt=True, standard=False)
def print_current_state(rt: Runtime) -> Any:
    atoms = _state_atoms(rt, "print-current-state")
    rt.trace.write("\n" + princ_to_string(lisp_list(atoms)) + "\n")
    return T


@builtin("PRINT-CURRENT-TASKS", rt=True, standard=False)
def print_current_tasks(rt: Runtime) -> Any:
    if rt.view.tasks is None:
        raise LispRuntimeError("print-current-tasks: no planner tasks are available to this evaluation")
    rt.trace.write("\n" + princ_to_string(from_term(rt.view.tasks())) + "\n")
    return T


@builtin("PRINT-CURRENT-PLAN", rt=True, standard=False)
def print_current_plan(rt: Runtime) -> Any:
    if rt.view.plan is None:
        raise LispRuntimeError("print-current-plan: no partial plan is available to this evaluation")
    steps = [s for s in rt.view.plan() if not (type(s) is tuple and s and str(s[0]).startswith("!!"))]
    for i, step in enumerate(steps, start=1):
        rt.trace.write(f"{i}: {princ_to_string(from_term(step))}\n")
    return T
