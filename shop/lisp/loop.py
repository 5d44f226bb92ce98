"""The ``loop`` macro: its clauses parsed into one :class:`~.ir.Loop` node.

Supported: the simple ``(loop form...)``; ``named``; ``with``; ``for``/``as``
with ``from``/``upfrom``/``downfrom``, ``to``/``upto``/``below``/``downto``/
``above``, ``by``, ``in``/``on`` (with ``by``), ``=``/``then``, ``across``,
``being the hash-keys``/``hash-values`` (with ``using``), destructuring
variable lists; ``repeat``; ``while``, ``until``, ``always``, ``never``,
``thereis``; ``collect``, ``append``, ``nconc``, ``count``, ``sum``,
``maximize``, ``minimize`` (with ``into``); ``do``; ``when``/``if``/
``unless`` with ``and``, ``else``, ``end`` and ``it``; ``return``;
``initially`` and ``finally``; ``loop-finish`` (in the loop's own body).  Clause keywords are recognised by name, in
any package.  Variables of ``for ... and ...`` are stepped one after the
other rather than in parallel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..terms import Dotted
from . import ir
from .values import NIL, Gensym

if TYPE_CHECKING:
    from .analyzer import Analyzer, Scope

__all__ = ["analyze_loop", "LOOP_FINISH"]

LOOP_FINISH = Gensym("LOOP-FINISH")
"""The key under which a loop's scope records the loop that ``loop-finish`` ends."""

_ACCUMULATE = {
    "COLLECT": "collect", "COLLECTING": "collect", "APPEND": "append", "APPENDING": "append",
    "NCONC": "nconc", "NCONCING": "nconc", "COUNT": "count", "COUNTING": "count", "SUM": "sum",
    "SUMMING": "sum", "MAXIMIZE": "max", "MAXIMIZING": "max", "MINIMIZE": "min", "MINIMIZING": "min",
}
_SIMPLE_TYPES = {"FIXNUM", "INTEGER", "FLOAT", "SINGLE-FLOAT", "DOUBLE-FLOAT", "NUMBER", "T", "SYMBOL", "LIST",
                 "CONS", "STRING", "CHARACTER"}
_MAIN = {"DO", "DOING", "RETURN", "WHEN", "IF", "UNLESS", "WHILE", "UNTIL", "ALWAYS", "NEVER", "THEREIS",
         "REPEAT", "FINALLY", "INITIALLY", "WITH", "FOR", "AS", "AND", "ELSE", "END", "NAMED", *_ACCUMULATE}


def _kw(x: Any) -> str | None:
    """The loop keyword X names (by symbol name), or None."""
    if type(x) is str:
        return x[1:] if x.startswith(":") else x
    return None


class _Parser:
    def __init__(self, a: Analyzer, form: Any, scope: Scope) -> None:
        self.a = a
        self.form = form
        self.toks = list(form[1:])
        self.i = 0
        self.outer = scope
        name: Any = NIL
        if self.peek_kw() == "NAMED":
            self.i += 1
            name = self.next("a block name after named")
        from .analyzer import _loop_block

        self.scope, self.block = _loop_block(a, scope, name)
        self.scope.blocks[LOOP_FINISH] = self.block  # what (loop-finish) leaves
        self.name = name
        self.inits: list[tuple[ir.Var, ir.Node]] = []
        self.drivers: list[tuple[Any, list[ir.Node]]] = []
        self.body: list[ir.Node] = []
        self.prologue: list[ir.Node] = []
        self.epilogue_forms: list[Any] = []
        self.result_form: Any = NIL
        self.default_acc: Any = None  # (symbol, kind)
        self.accs: dict[Any, str] = {}
        self.tails: dict[Any, ir.Var] = {}
        self.flag_result: Any = None

    # -- tokens -------------------------------------------------------------------------
    def peek(self) -> Any:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def peek_kw(self) -> str | None:
        return _kw(self.peek()) if self.i < len(self.toks) else None

    def done(self) -> bool:
        return self.i >= len(self.toks)

    def next(self, what: str) -> Any:
        if self.done():
            raise self.a.error(f"loop: expected {what}, found the end of the loop", self.form)
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def skip_type(self) -> None:
        k = self.peek_kw()
        if k == "OF-TYPE":
            self.i += 2
        elif k in _SIMPLE_TYPES and not self.done():
            self.i += 1

    # -- variables ----------------------------------------------------------------------------
    def bind(self, name: Any, init: ir.Node) -> ir.Var:
        var = self.a.new_var(name, self.scope)
        self.scope.vars[name] = var
        self.inits.append((var, init))
        return var

    def hidden(self, init: ir.Node, hint: str) -> ir.Var:
        return self.bind(Gensym(hint), init)

    def analyze(self, form: Any, inner: bool = True) -> ir.Node:
        if inner:
            fn = self.scope.fn
            fn.loop_depth += 1
            try:
                return self.a.analyze(form, self.scope)
            finally:
                fn.loop_depth -= 1
        return self.a.analyze(form, self.scope)

    def pattern(self, spec: Any, value: ir.Var, post: list[ir.Node]) -> None:
        """Bind the variables of the destructuring SPEC; POST takes VALUE apart."""
        from .analyzer import _destructure

        binds: list[Any] = []
        _destructure(spec, value.name, binds)
        for name, source in binds:
            var = self.bind(name, ir.Const(NIL))
            var.assigned = True
            post.append(ir.Setq(var, self.analyze(source)))

    def driver_var(self, spec: Any, post: list[ir.Node]) -> ir.Var:
        if type(spec) is tuple or type(spec) is Dotted:
            if spec == ():
                return self.hidden(ir.Const(NIL), "IGNORE")
            var = self.hidden(ir.Const(NIL), "ITEM")
            var.assigned = True
            self.pattern(spec, var, post)
            return var
        var = self.bind(spec, ir.Const(NIL))
        var.assigned = True
        return var

    # -- clauses ------------------------------------------------------------------------------
    def parse(self) -> ir.Node:
        if self.toks and type(self.toks[0]) is tuple:
            return self.simple()
        while not self.done():
            self.clause(self.body, top=True)
        return self.build()

    def simple(self) -> ir.Node:
        for f in self.toks:
            self.body.append(self.analyze(f))
        return ir.Loop(self.block, [], [], self.body, [], ir.Const(NIL), None)

    def clause(self, out: list[ir.Node], top: bool = False) -> None:
        tok = self.next("a loop clause")
        k = _kw(tok)
        if k in ("WITH",) and top:
            self.with_clause()
        elif k in ("FOR", "AS") and top:
            self.for_clause()
        elif k == "REPEAT" and top:
            count = self.analyze(self.next("a count after repeat"), inner=False)
            cursor = self.hidden(ir.Const(0), "REPEAT")
            self.drivers.append((ir.RepeatDriver(count, cursor), []))
        elif k == "INITIALLY" and top:
            while not self.done() and type(self.peek()) is tuple:
                self.prologue.append(self.analyze(self.next("a form"), inner=False))
        elif k == "FINALLY" and top:
            while not self.done() and type(self.peek()) is tuple:
                self.epilogue_forms.append(self.next("a form"))
        elif k in ("DO", "DOING"):
            forms = []
            while not self.done() and type(self.peek()) is tuple:
                forms.append(self.next("a form"))
            if not forms:
                raise self.a.error("loop: expected forms after do", self.form)
            out.extend(self.analyze(f) for f in forms)
        elif k == "RETURN":
            value = self.next("a form after return")
            out.append(self.analyze(("RETURN-FROM", self.name, value)))
        elif k in _ACCUMULATE:
            self.accumulate(_ACCUMULATE[k], out)
        elif k in ("WHILE", "UNTIL"):
            test = self.analyze(self.next(f"a test after {k.lower()}"))
            out.append(ir.BreakIf(test, k == "WHILE"))
        elif k in ("ALWAYS", "NEVER"):
            test = self.next(f"a test after {k.lower()}")
            exit_form = ("RETURN-FROM", self.name, NIL)
            out.append(self.analyze(("UNLESS", test, exit_form) if k == "ALWAYS" else ("WHEN", test, exit_form)))
            self.flag_result = "T"
        elif k == "THEREIS":
            g = Gensym("IT")
            test = self.next("a test after thereis")
            out.append(self.analyze(("LET", ((g, test),), ("WHEN", g, ("RETURN-FROM", self.name, g)))))
            self.flag_result = NIL
        elif k in ("WHEN", "IF", "UNLESS"):
            self.conditional(k, out)
        else:
            raise self.a.error(f"loop: unknown or misplaced clause {tok if type(tok) is str else '(...)'}",
                               self.form)

    def with_clause(self) -> None:
        while True:
            name = self.next("a variable after with")
            self.skip_type()
            init: ir.Node = ir.Const(NIL)
            if self.peek_kw() == "=":
                self.i += 1
                init = self.analyze(self.next("a form after ="), inner=False)
            if type(name) is tuple:
                var = self.hidden(init, "WITH")
                post: list[ir.Node] = []
                self.pattern(name, var, post)
                self.prologue.extend(post)
            else:
                self.bind(name, init)
            if self.peek_kw() == "AND":
                self.i += 1
                continue
            return

    def for_clause(self) -> None:
        while True:
            spec = self.next("a variable after for")
            self.skip_type()
            k = self.peek_kw()
            if k in ("IN", "ON"):
                self.i += 1
                self.list_driver(spec, k == "ON")
            elif k == "=":
                self.i += 1
                self.equals_driver(spec)
            elif k == "ACROSS":
                self.i += 1
                vector = self.analyze(self.next("a vector after across"), inner=False)
                post: list[ir.Node] = []
                var = self.driver_var(spec, post)
                cursor = self.hidden(ir.Const(0), "INDEX")
                self.drivers.append((ir.VectorDriver(var, vector, cursor), post))
            elif k == "BEING":
                self.i += 1
                self.hash_driver(spec)
            elif k in ("FROM", "UPFROM", "DOWNFROM", "TO", "UPTO", "BELOW", "DOWNTO", "ABOVE", "BY"):
                self.range_driver(spec)
            else:
                raise self.a.error(f"loop: expected in, on, =, across, being or from after the for variable, "
                                   f"found {self.peek()}", self.form)
            if self.peek_kw() == "AND":
                self.i += 1
                continue
            return

    def list_driver(self, spec: Any, on: bool) -> None:
        items = self.analyze(self.next("a list"), inner=False)
        by = None
        if self.peek_kw() == "BY":
            self.i += 1
            by = self.analyze(self.next("a function after by"), inner=False)
        cursor = self.hidden(ir.Const(NIL), "TAIL")
        post: list[ir.Node] = []
        var = self.driver_var(spec, post)
        self.drivers.append((ir.ListDriver(var, items, on, by, cursor), post))

    def equals_driver(self, spec: Any) -> None:
        init_form = self.next("a form after =")
        then_form = None
        if self.peek_kw() == "THEN":
            self.i += 1
            then_form = self.next("a form after then")
        post: list[ir.Node] = []
        var = self.driver_var(spec, post)
        init = self.analyze(init_form)
        then = self.analyze(then_form) if then_form is not None else None
        self.drivers.append((ir.EqualsDriver(var, init, then), post))

    def hash_driver(self, spec: Any) -> None:
        if self.peek_kw() in ("EACH", "THE"):
            self.i += 1
        what = self.peek_kw()
        if what not in ("HASH-KEY", "HASH-KEYS", "HASH-VALUE", "HASH-VALUES"):
            raise self.a.error("loop: only hash-keys and hash-values can follow being", self.form)
        self.i += 1
        if self.peek_kw() not in ("IN", "OF"):
            raise self.a.error("loop: expected in or of after the hash-keys", self.form)
        self.i += 1
        table = self.analyze(self.next("a hash table"), inner=False)
        other = None
        if self.peek_kw() == "USING":
            self.i += 1
            using = self.next("(hash-value var) after using")
            if type(using) is not tuple or len(using) != 2:
                raise self.a.error("loop: expected (hash-value var) or (hash-key var) after using", self.form)
            other = using[1]
        keys = what.startswith("HASH-KEY")
        post: list[ir.Node] = []
        var = self.driver_var(spec, post)
        other_var = None
        if other is not None:
            other_var = self.bind(other, ir.Const(NIL))
            other_var.assigned = True
        cursor = self.hidden(ir.Const(0), "ENTRY")
        driver = ir.HashDriver(var if keys else other_var, other_var if keys else var, table, cursor)
        self.drivers.append((driver, post))

    def range_driver(self, spec: Any) -> None:
        start: Any = None
        end: Any = None
        step: Any = None
        direction = ""
        test = ""
        while self.peek_kw() in ("FROM", "UPFROM", "DOWNFROM", "TO", "UPTO", "BELOW", "DOWNTO", "ABOVE", "BY"):
            k = _kw(self.next("a range keyword")) or ""
            value = self.next(f"a form after {k.lower()}")
            if k in ("FROM", "UPFROM", "DOWNFROM"):
                start = value
                if k != "FROM":
                    direction = "up" if k == "UPFROM" else "down"
            elif k == "BY":
                step = value
            else:
                end = value
                test = {"TO": "", "UPTO": "<=", "BELOW": "<", "DOWNTO": ">=", "ABOVE": ">"}[k]
                if k in ("DOWNTO", "ABOVE"):
                    direction = "down"
                elif k != "TO":
                    direction = "up"
        down = direction == "down"
        if test == "" and end is not None:
            test = ">=" if down else "<="
        start_node = self.analyze(start if start is not None else 0, inner=False)
        end_node = None
        if end is not None:
            end_node = ir.Ref(self.hidden(self.analyze(end, inner=False), "END"))
        step_node: ir.Node = ir.Const(1)
        if step is not None:
            step_node = ir.Ref(self.hidden(self.analyze(step, inner=False), "STEP"))
        if down:
            step_node = ir.Call("-", [step_node], True)
        if type(spec) is not str and type(spec) is not Gensym:
            raise self.a.error("loop: an arithmetic for needs a variable, not a list", self.form)
        var = self.bind(spec, start_node)
        var.assigned = True
        self.drivers.append((ir.RangeDriver(var, ir.Ref(var), end_node, step_node, test), []))

    def accumulate(self, kind: str, out: list[ir.Node], it: Any = None) -> None:
        value_form = self.next(f"a form after {kind}")
        if it is not None and _kw(value_form) == "IT":
            value_form = it
        into = None
        if self.peek_kw() == "INTO":
            self.i += 1
            into = self.next("a variable after into")
        self.skip_type()
        list_kind = kind in ("collect", "append", "nconc")
        if into is None:
            if self.default_acc is None:
                sym = Gensym("RESULT")
                self._acc(sym, kind)
                self.default_acc = (sym, kind)
            sym = self.default_acc[0]
        else:
            sym = into
            if sym not in self.accs:
                self._acc(sym, kind)
        if list_kind:
            head = self.scope.vars[sym]
            assert isinstance(head, ir.Var)
            head.assigned = True
            out.append(ir.Collect(head, self.tails[sym], self.analyze(value_form), kind))
            return
        if kind == "sum":
            update: Any = ("SETQ", sym, ("+", sym, value_form))
        elif kind == "count":
            update = ("WHEN", value_form, ("SETQ", sym, ("1+", sym)))
        else:
            g = Gensym("VALUE")
            op = "MAX" if kind == "max" else "MIN"
            update = ("LET", ((g, value_form),), ("SETQ", sym, ("IF", sym, (op, sym, g), g)))
        out.append(self.analyze(update))

    def _acc(self, sym: Any, kind: str) -> None:
        init = 0 if kind in ("sum", "count") else NIL
        var = self.bind(sym, ir.Const(init))
        var.assigned = True
        self.accs[sym] = kind
        if kind in ("collect", "append", "nconc"):
            tail = self.hidden(ir.Const(NIL), "TAIL")
            tail.assigned = True
            self.tails[sym] = tail

    def conditional(self, k: str, out: list[ir.Node]) -> None:
        test_form = self.next(f"a test after {k.lower()}")
        it = Gensym("IT")
        it_var = self.bind(it, ir.Const(NIL))
        it_var.assigned = True
        then: list[ir.Node] = []
        otherwise: list[ir.Node] = []
        self.branch(then, it)
        if self.peek_kw() == "ELSE":
            self.i += 1
            self.branch(otherwise, it)
        if self.peek_kw() == "END":
            self.i += 1
        test = self.analyze(("SETQ", it, test_form))
        if k == "UNLESS":
            out.append(ir.If(test, ir.Progn(otherwise) if otherwise else ir.Const(NIL),
                             ir.Progn(then) if then else ir.Const(NIL)))
        else:
            out.append(ir.If(test, ir.Progn(then) if then else ir.Const(NIL),
                             ir.Progn(otherwise) if otherwise else ir.Const(NIL)))

    def branch(self, out: list[ir.Node], it: Any) -> None:
        while True:
            k = self.peek_kw()
            if k in _ACCUMULATE:
                self.i += 1
                self.accumulate(_ACCUMULATE[k], out, it)
            elif k == "RETURN":
                self.i += 1
                value = self.next("a form after return")
                if _kw(value) == "IT":
                    value = it
                out.append(self.analyze(("RETURN-FROM", self.name, value)))
            else:
                self.clause(out)
            if self.peek_kw() == "AND":
                self.i += 1
                continue
            return

    # -- the node -------------------------------------------------------------------------------
    def build(self) -> ir.Node:
        epilogue = list(self.epilogue_forms)
        result: Any = NIL
        if self.default_acc is not None:
            sym, kind = self.default_acc
            result = ("IF", sym, sym, 0) if kind in ("max", "min") else sym
        elif self.flag_result is not None:
            result = self.flag_result
        if epilogue:
            last = epilogue[-1]
            if type(last) is tuple and len(last) in (1, 2) and _kw(last[0]) == "RETURN":
                epilogue.pop()
                result = last[1] if len(last) == 2 else NIL
        epilogue_nodes = [self.analyze(f, inner=False) for f in epilogue]
        result_node = self.analyze(result, inner=False)
        first = None
        if len(self.drivers) > 1:
            first = ir.Var(Gensym("FIRST"), self.scope.fn, self.a.t.fresh("v"))
        return ir.Loop(self.block, self.inits, self.drivers, self.body, epilogue_nodes, result_node, first,
                       self.prologue)


def analyze_loop(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return _Parser(a, form, scope).parse()
