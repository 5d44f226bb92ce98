"""Forms to the intermediate form: special forms, macros, scoping, the sandbox check.

Every form is resolved once here.  A symbol becomes a lexical :class:`Var`,
a global (special) variable, or a constant; a call becomes a builtin call,
a call of a program's function, a local function call or a ``funcall``; the
standard macros (``when``, ``cond``, ``case``, ``setf`` and its places,
``incf``, ``push``, ``dolist``, ``do``, ``loop``...) are expanded.  An
operator that the sandbox refuses is refused here, before anything runs,
with the position of its form.  ``setf`` and friends on places build their
temporaries from uninterned symbols, so user code cannot name them.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from ..reader import SourceText
from ..terms import Dotted, LispString
from . import ir
from .builtins import BUILTINS
from .errors import LispProgramError, LispSandboxError, Where
from .printer import prin1_to_string
from .sandbox import PACKAGE_SETUP, REFUSED_VARIABLES, refusal
from .values import NIL, Character, Gensym, VectorLiteral, literal_value

__all__ = ["Analyzer", "Tables", "form_text", "CONSTANTS"]

CONSTANTS: dict[str, Any] = {
    "MOST-POSITIVE-FIXNUM": (1 << 62) - 1,
    "MOST-NEGATIVE-FIXNUM": -(1 << 62),
    "PI": 3.141592653589793,
    "ARRAY-DIMENSION-LIMIT": (1 << 62) - 1,
    "ARRAY-TOTAL-SIZE-LIMIT": (1 << 62) - 1,
    "CALL-ARGUMENTS-LIMIT": (1 << 62) - 1,
    "LAMBDA-PARAMETERS-LIMIT": (1 << 62) - 1,
    "CHAR-CODE-LIMIT": 1114112,
}

_LAMBDA_KEYWORDS = ("&OPTIONAL", "&REST", "&BODY", "&KEY", "&ALLOW-OTHER-KEYS", "&AUX", "&WHOLE", "&ENVIRONMENT")

_UNSUPPORTED = {
    "TAGBODY": "tagbody/go", "GO": "tagbody/go", "PROG": "prog (tagbody)", "PROG*": "prog* (tagbody)",
    "DEFMACRO": "defmacro", "MACROLET": "macrolet", "SYMBOL-MACROLET": "symbol-macrolet",
    "DEFINE-SYMBOL-MACRO": "define-symbol-macro", "DEFCLASS": "defclass",
    "DEFGENERIC": "defgeneric", "DEFMETHOD": "defmethod", "MAKE-INSTANCE": "CLOS objects",
    "DEFTYPE": "deftype", "DEFINE-CONDITION": "define-condition", "DEFSETF": "defsetf",
    "DEFINE-MODIFY-MACRO": "define-modify-macro", "DEFINE-SETF-EXPANDER": "define-setf-expander",
    "HANDLER-BIND": "handler-bind", "RESTART-CASE": "restart-case", "WITH-SLOTS": "with-slots",
    "WITH-ACCESSORS": "with-accessors", "MULTIPLE-VALUE-CALL": "multiple-value-call",
    "WITH-HASH-TABLE-ITERATOR": "with-hash-table-iterator", "WITH-SIMPLE-RESTART": "with-simple-restart",
    "COMPILER-LET": "compiler-let",
}


def form_text(form: Any, limit: int = 80) -> str:
    """A form printed for an error message (cut at LIMIT characters)."""
    try:
        text = prin1_to_string(literal_value(form))
    except Exception:  # a form the printer cannot print is still an error to report
        text = repr(form)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_sym(x: Any) -> bool:
    return type(x) is str or type(x) is Gensym


def _is_nil(x: Any) -> bool:
    return type(x) is tuple and x == ()


def _items(x: Any) -> tuple[Any, ...]:
    return x if type(x) is tuple else ()


@dataclass
class Tables:
    """What the program's files have declared so far (shared by its analyses)."""

    specials: set[str] = field(default_factory=set)
    constants: set[str] = field(default_factory=set)
    functions: set[str] = field(default_factory=set)
    shadowed: set[str] = field(default_factory=set)
    accessors: dict[str, tuple[str, int]] = field(default_factory=dict)  # defstruct slot readers
    counter: Iterator[int] = field(default_factory=lambda: itertools.count(1))

    def fresh(self, prefix: str) -> str:
        return f"{prefix}{next(self.counter)}"

    def is_builtin(self, name: str) -> bool:
        b = BUILTINS.get(name)
        return b is not None and name not in self.functions and name not in self.shadowed

    def defines(self, name: str) -> bool:
        return name in self.functions


class Scope:
    __slots__ = ("vars", "funs", "blocks", "parent", "fn")

    def __init__(self, parent: Scope | None, fn: ir.FnInfo) -> None:
        self.vars: dict[Any, ir.Var | str] = {}  # a str value: a locally special variable
        self.funs: dict[Any, ir.Var] = {}
        self.blocks: dict[Any, ir.BlockInfo] = {}
        self.parent = parent
        self.fn = fn

    def child(self, fn: ir.FnInfo | None = None) -> Scope:
        return Scope(self, fn or self.fn)

    def find(self, table: str, key: Any) -> Any:
        s: Scope | None = self
        while s is not None:
            d = getattr(s, table)
            if key in d:
                return d[key]
            s = s.parent
        return None


def _capture(var: ir.Var, fn: ir.FnInfo) -> None:
    """VAR is used inside FN: every function between its own and FN captures it."""
    f: ir.FnInfo | None = fn
    while f is not None and f is not var.fn:
        var.captured = True
        if var not in f.free:
            f.free.append(var)
        f = f.parent


class Analyzer:
    """Turns the forms of one source (or one planner form) into IR."""

    def __init__(self, tables: Tables, source: SourceText | None = None, filename: str | None = None,
                 splice: bool = False) -> None:
        self.t = tables
        self.source = source
        self.filename = filename or (source.filename if source else "<lisp>")
        self.splice = splice
        self.spliced: set[str] = set()
        self.where_stack: list[tuple[Where, Any]] = []
        self.toplevel_fn = ir.FnInfo(None, "toplevel")

    # -- positions and errors -------------------------------------------------------------
    def _position(self, form: Any) -> Where | None:
        if self.source is None or type(form) not in (tuple, Dotted):
            return None
        pos = self.source.where(form)
        return (self.filename, pos[0], pos[1]) if pos else None

    def here(self) -> tuple[Where, Any] | None:
        return self.where_stack[-1] if self.where_stack else None

    def error(self, message: str, form: Any = None, cls: type = LispProgramError) -> Exception:
        here = self.here()
        where = here[0] if here else (self.filename, None, None)
        shown = form if form is not None else (here[1] if here else None)
        return cls(message, where, form_text(shown) if shown is not None else None)  # type: ignore[no-any-return]

    def refuse(self, name: str, why: str, form: Any) -> Exception:
        return self.error(f"{name} is refused: {why}", form, LispSandboxError)

    # -- entry points -----------------------------------------------------------------------
    def toplevel(self, form: Any) -> ir.Node:
        """A top-level form of a file (package set-up forms are ignored here)."""
        scope = Scope(None, self.toplevel_fn)
        return self.analyze_top(form, scope)

    def analyze_top(self, form: Any, scope: Scope) -> ir.Node:
        if type(form) is tuple and form and _is_sym(form[0]):
            head = form[0]
            if head in PACKAGE_SETUP:
                return self._node(ir.Const(NIL), form)
            if head == "SHADOW" or head == "SHADOWING-IMPORT":
                return self._node(ir.Const(NIL), form)
            if head == "PROGN":
                return self._with_pos(form, lambda: ir.Progn([self.analyze_top(f, scope) for f in form[1:]]))
            if head == "EVAL-WHEN":
                return self._with_pos(form, lambda: self._eval_when(form, scope, top=True))
            if head == "DECLAIM":
                return self._with_pos(form, lambda: self._declaim(form))
        return self.analyze(form, scope)

    def expression(self, form: Any) -> ir.Node:
        """A form of the planner's (call, eval, assign): ?variables are spliced."""
        scope = Scope(None, self.toplevel_fn)
        return self.analyze(form, scope)

    # -- the dispatcher ---------------------------------------------------------------------
    def _node(self, node: ir.Node, form: Any = None) -> ir.Node:
        if node.pos is None:
            node.pos = self.here()
        return node

    def _with_pos(self, form: Any, build: Callable[[], ir.Node]) -> ir.Node:
        where = self._position(form)
        if where is not None:
            self.where_stack.append((where, form))
        try:
            node = build()
            if node.pos is None:
                node.pos = self.here()
            return node
        finally:
            if where is not None:
                self.where_stack.pop()

    def analyze(self, form: Any, scope: Scope) -> ir.Node:
        t = type(form)
        if t is str or t is Gensym:
            return self._node(self.symbol(form, scope))
        if t is tuple:
            if not form:
                return self._node(ir.Const(NIL))
            return self._with_pos(form, lambda: self.compound(form, scope))
        if t is Dotted:
            raise self.error("a dotted list is not a form", form)
        if t is VectorLiteral:
            return self._node(ir.Const(literal_value(form)))
        return self._node(ir.Const(form))

    def body(self, forms: Any, scope: Scope, doc: bool = False) -> ir.Node:
        """A body (implicit progn): leading declarations (and a docstring) skipped."""
        forms = list(forms)
        while forms:
            f = forms[0]
            if type(f) is tuple and f and f[0] == "DECLARE" or doc and type(f) is LispString and len(forms) > 1:
                forms.pop(0)
            else:
                break
        if not forms:
            return self._node(ir.Const(NIL))
        if len(forms) == 1:
            return self.analyze(forms[0], scope)
        return self._node(ir.Progn([self.analyze(f, scope) for f in forms]))

    def _declared_specials(self, forms: Any) -> set[Any]:
        out: set[Any] = set()
        for f in forms:
            if not (type(f) is tuple and f and f[0] == "DECLARE"):
                if type(f) is LispString:
                    continue
                break
            for spec in f[1:]:
                if type(spec) is tuple and spec and spec[0] == "SPECIAL":
                    out.update(spec[1:])
        return out

    # -- symbols --------------------------------------------------------------------------------
    def symbol(self, sym: Any, scope: Scope) -> ir.Node:
        if sym == "T" or (type(sym) is str and sym.startswith(":")):
            return ir.Const(sym)
        found = scope.find("vars", sym)
        if isinstance(found, ir.Var):
            _capture(found, scope.fn)
            return ir.Ref(found)
        if type(sym) is Gensym:
            raise self.error(f"the variable {sym} is unbound")
        if found is None and self.splice and sym.startswith("?"):
            self.spliced.add(sym)
            return ir.Splice(sym)
        if sym in REFUSED_VARIABLES:
            raise self.refuse(sym, REFUSED_VARIABLES[sym], sym)
        if sym in CONSTANTS and sym not in self.t.specials:
            return ir.Const(CONSTANTS[sym])
        return ir.GRef(sym)

    def new_var(self, name: Any, scope: Scope, kind: str = "var") -> ir.Var:
        if not _is_sym(name) or name == "T" or (type(name) is str and name.startswith(":")):
            raise self.error(f"expected a variable name, found {form_text(name)}")
        if name in CONSTANTS or name in self.t.constants:
            raise self.error(f"the constant {name} cannot be bound")
        if name in REFUSED_VARIABLES:
            raise self.refuse(name, REFUSED_VARIABLES[name], name)
        return ir.Var(name, scope.fn, self.t.fresh("v"), kind)

    def _binding(self, name: Any, scope: Scope, into: Scope, specials: set[Any]) -> ir.Var | str:
        """Bind NAME in INTO: a lexical Var, or (for a special variable) its name."""
        if type(name) is str and (name in self.t.specials or name in specials):
            if name in self.t.constants or name in CONSTANTS:
                raise self.error(f"the constant {name} cannot be bound")
            into.vars[name] = name
            return name
        var = self.new_var(name, scope)
        into.vars[name] = var
        return var

    # -- compound forms -------------------------------------------------------------------------
    def compound(self, form: tuple[Any, ...], scope: Scope) -> ir.Node:
        head = form[0]
        if _is_sym(head):
            local = scope.find("funs", head)
            if local is not None:
                _capture(local, scope.fn)
                return ir.LCall(local, self.args(form[1:], scope))
            special = _SPECIAL.get(head) if type(head) is str else None
            if special is not None and not self.t.defines(head):
                return special(self, form, scope)
            if type(head) is str and head in _UNSUPPORTED and not self.t.defines(head):
                raise self.error(f"{_UNSUPPORTED[head]} is not supported by the interpreter", form)
            if type(head) is str and head.startswith("?") and self.splice and scope.find("vars", head) is None:
                self.spliced.add(head)
                return ir.FCall(ir.SpliceData(head), self.args(form[1:], scope))
            return self.call(head, form[1:], scope, form)
        if type(head) is tuple and head and head[0] == "LAMBDA":
            return ir.FCall(self.lambda_form(head, scope, "LAMBDA"), self.args(form[1:], scope))
        raise self.error(f"illegal function call: the head {form_text(head)} is not a function name", form)

    def args(self, forms: Any, scope: Scope) -> list[ir.Node]:
        if type(forms) is not tuple:
            raise self.error("a dotted argument list is not a form")
        return [self.analyze(f, scope) for f in forms]

    def call(self, name: Any, arg_forms: Any, scope: Scope, form: Any) -> ir.Node:
        if type(name) is Gensym:
            raise self.error(f"the function {name} is undefined", form)
        if not self.t.defines(name):
            why = refusal(name)
            if why is not None:
                raise self.refuse(name, why, form)
        args = self.args(arg_forms, scope)
        return ir.Call(name, args, self.t.is_builtin(name) and BUILTINS[name].standard)

    def function_ref(self, name: Any, scope: Scope, form: Any) -> ir.Node:
        if type(name) is tuple and name and name[0] == "LAMBDA":
            return self.lambda_form(name, scope, "LAMBDA")
        if not _is_sym(name):
            raise self.error(f"expected a function name, found {form_text(name)}", form)
        local = scope.find("funs", name)
        if local is not None:
            _capture(local, scope.fn)
            return ir.Ref(local)
        if not self.t.defines(name):
            why = refusal(name)
            if why is not None:
                raise self.refuse(name, why, form)
        return ir.FRef(name, self.t.is_builtin(name) and BUILTINS[name].standard)

    # -- lambda lists ---------------------------------------------------------------------------
    def lambda_form(self, form: Any, scope: Scope, name: str) -> ir.Lambda:
        if len(form) < 2 or type(form[1]) is not tuple:
            raise self.error("expected (lambda lambda-list body...)", form)
        return self.make_lambda(form[1], form[2:], scope, f"(LAMBDA {form_text(form[1], 40)})", None)

    def make_lambda(self, lambda_list: Any, body: Any, scope: Scope, name: str, block: Any,
                    define: str | None = None) -> ir.Lambda:
        fn = ir.FnInfo(scope.fn, name)
        inner = Scope(scope, fn)
        specials = self._declared_specials(body)
        req: list[ir.Var] = []
        opt: list[tuple[ir.Var, ir.Node | None, ir.Var | None]] = []
        rest: ir.Var | None = None
        keys: list[tuple[str, ir.Var, ir.Node | None, ir.Var | None]] = []
        aux: list[tuple[ir.Var, ir.Node]] = []
        special_params: list[tuple[ir.Var, str]] = []
        key_seen = allow_other = False
        mode = "req"

        def param(sym: Any) -> ir.Var:
            if type(sym) is str and (sym in self.t.specials or sym in specials):
                var = self.new_var(Gensym(sym), inner)
                special_params.append((var, sym))
                inner.vars[sym] = sym
                return var
            var = self.new_var(sym, inner)
            inner.vars[sym] = var
            return var

        if type(lambda_list) is not tuple:
            raise self.error(f"expected a lambda list, found {form_text(lambda_list)}")
        for item in lambda_list:
            if item in _LAMBDA_KEYWORDS:
                if item in ("&WHOLE", "&ENVIRONMENT"):
                    raise self.error(f"{item} is not supported in a lambda list")
                if item == "&ALLOW-OTHER-KEYS":
                    allow_other = True
                    continue
                mode = {"&OPTIONAL": "opt", "&REST": "rest", "&BODY": "rest", "&KEY": "key", "&AUX": "aux"}[item]
                if mode == "key":
                    key_seen = True
                continue
            if mode == "req":
                req.append(param(item))
            elif mode == "opt":
                sym, init, sup = self._param_spec(item)
                init_node = self.analyze(init, inner) if init is not None else None
                var = param(sym)
                opt.append((var, init_node, param(sup) if sup is not None else None))
            elif mode == "rest":
                if rest is not None:
                    raise self.error("more than one &rest parameter")
                rest = param(item)
            elif mode == "key":
                if type(item) is tuple and item and type(item[0]) is tuple:
                    keyword, sym = item[0][0], item[0][1]
                    init = item[1] if len(item) > 1 else None
                    sup = item[2] if len(item) > 2 else None
                else:
                    sym, init, sup = self._param_spec(item)
                    keyword = ":" + sym if type(sym) is str else sym
                init_node = self.analyze(init, inner) if init is not None else None
                var = param(sym)
                keys.append((keyword, var, init_node, param(sup) if sup is not None else None))
            else:
                sym, init, _ = self._param_spec(item)
                init_node = self.analyze(init, inner) if init is not None else ir.Const(NIL)
                aux.append((param(sym), init_node))
        info = None
        if block is not None:
            fn.loop_depth = 0
            info = ir.BlockInfo(block, fn, -1, True, self.t.fresh("r"))
            inner.blocks[block] = info
        body_node = self.body(body, inner, doc=True)
        return ir.Lambda(fn, define or name, req, opt, rest, keys, key_seen, allow_other, aux, body_node, info,
                         special_params)

    def _param_spec(self, item: Any) -> tuple[Any, Any, Any]:
        if type(item) is tuple:
            if not item:
                raise self.error("an empty parameter specification")
            return item[0], item[1] if len(item) > 1 else None, item[2] if len(item) > 2 else None
        return item, None, None

    # -- toplevel-ish definitions ------------------------------------------------------------
    def _declaim(self, form: Any) -> ir.Node:
        for spec in form[1:]:
            if type(spec) is tuple and spec and spec[0] == "SPECIAL":
                self.t.specials.update(s for s in spec[1:] if type(s) is str)
        return ir.Const(NIL)

    def _eval_when(self, form: Any, scope: Scope, top: bool = False) -> ir.Node:
        if len(form) < 2 or type(form[1]) is not tuple:
            raise self.error("expected (eval-when (situations...) body...)", form)
        situations = {s.lstrip(":") if type(s) is str else s for s in form[1]}
        if not situations & {"EXECUTE", "LOAD-TOPLEVEL", "EVAL", "LOAD"}:
            return ir.Const(NIL)
        if top:
            return ir.Progn([self.analyze_top(f, scope) for f in form[2:]] or [ir.Const(NIL)])
        return self.body(form[2:], scope)


# -- special forms and macros --------------------------------------------------------------------

_SPECIAL: dict[str, Callable[[Analyzer, Any, Scope], ir.Node]] = {}


def special(*names: str) -> Callable[[Callable[[Analyzer, Any, Scope], ir.Node]],
                                     Callable[[Analyzer, Any, Scope], ir.Node]]:
    def register(fn: Callable[[Analyzer, Any, Scope], ir.Node]) -> Callable[[Analyzer, Any, Scope], ir.Node]:
        for name in names:
            _SPECIAL[name] = fn
        return fn

    return register


def _arity(a: Analyzer, form: Any, low: int, high: int | None, shape: str) -> None:
    n = len(form) - 1
    if n < low or (high is not None and n > high):
        raise a.error(f"expected {shape}, found {n} argument{'s' if n != 1 else ''}", form)


def _contains_spliced(x: Any) -> bool:
    t = type(x)
    if t is str:
        return bool(x.startswith("?"))
    if t is tuple:
        return any(_contains_spliced(e) for e in x)
    if t is Dotted:
        return any(_contains_spliced(e) for e in x.items) or _contains_spliced(x.tail)
    return False


@special("QUOTE")
def _quote(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 1, "(quote datum)")
    datum = form[1]
    if a.splice and _contains_spliced(datum):
        a.spliced.update(_spliced_names(datum))
        return ir.SpliceData(datum)
    return ir.Const(literal_value(datum))


def _spliced_names(x: Any) -> Iterator[str]:
    t = type(x)
    if t is str and x.startswith("?"):
        yield x
    elif t is tuple:
        for e in x:
            yield from _spliced_names(e)
    elif t is Dotted:
        for e in x.items:
            yield from _spliced_names(e)
        yield from _spliced_names(x.tail)


@special("FUNCTION")
def _function(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 1, "(function name)")
    return a.function_ref(form[1], scope, form)


@special("LAMBDA")
def _lambda(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return a.lambda_form(form, scope, "LAMBDA")


@special("IF")
def _if(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 3, "(if test then [else])")
    else_ = a.analyze(form[3], scope) if len(form) > 3 else ir.Const(NIL)
    return ir.If(a.analyze(form[1], scope), a.analyze(form[2], scope), else_)


@special("PROGN", "LOCALLY")
def _progn(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return a.body(form[1:], scope)


@special("THE")
def _the(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 2, "(the type form)")
    return a.analyze(form[2], scope)


@special("DECLARE")
def _declare(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return ir.Const(NIL)


@special("EVAL-WHEN")
def _eval_when(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return a._eval_when(form, scope)


@special("DECLAIM")
def _declaim(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return a._declaim(form)


def _bindings(a: Analyzer, form: Any) -> list[tuple[Any, Any]]:
    if len(form) < 2 or type(form[1]) is not tuple:
        raise a.error(f"expected ({form[0].lower()} (bindings...) body...)", form)
    out = []
    for b in form[1]:
        if _is_sym(b):
            out.append((b, None))
        elif type(b) is tuple and 1 <= len(b) <= 2 and _is_sym(b[0]):
            out.append((b[0], b[1] if len(b) > 1 else None))
        else:
            raise a.error(f"expected a binding (var init), found {form_text(b)}", form)
    return out


@special("LET", "LET*")
def _let(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    sequential = form[0] == "LET*"
    pairs = _bindings(a, form)
    specials = a._declared_specials(form[2:])
    inner = scope.child()
    binds: list[tuple[ir.Var | str, ir.Node]] = []
    for name, init in pairs:
        value = a.analyze(init, inner if sequential else scope) if init is not None else ir.Const(NIL)
        binds.append((a._binding(name, scope, inner, specials), value))
    for name in specials:
        if name not in inner.vars and type(name) is str:
            inner.vars[name] = name  # a free declaration: references are to the global
    body = a.body(form[2:], inner)
    return ir.Let(binds, body, sequential) if binds else body


def _assign(a: Analyzer, name: Any, value: ir.Node, scope: Scope, form: Any) -> ir.Node:
    if not _is_sym(name) or name == "T" or (type(name) is str and name.startswith(":")):
        raise a.error(f"expected a variable to assign, found {form_text(name)}", form)
    found = scope.find("vars", name)
    if isinstance(found, ir.Var):
        _capture(found, scope.fn)
        found.assigned = True
        return ir.Setq(found, value)
    if type(name) is Gensym:
        raise a.error(f"the variable {name} is unbound", form)
    if name in CONSTANTS or name in a.t.constants:
        raise a.error(f"the constant {name} cannot be assigned", form)
    if name in REFUSED_VARIABLES:
        raise a.refuse(name, REFUSED_VARIABLES[name], form)
    return ir.GSetq(name, value)


@special("SETQ")
def _setq(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) % 2 != 1:
        raise a.error("expected (setq var value ...) with an even number of arguments", form)
    nodes = [_assign(a, form[i], a.analyze(form[i + 1], scope), scope, form) for i in range(1, len(form), 2)]
    return nodes[0] if len(nodes) == 1 else ir.Progn(nodes) if nodes else ir.Const(NIL)


@special("BLOCK")
def _block(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2 or not (_is_sym(form[1]) or _is_nil(form[1])):
        raise a.error("expected (block name body...)", form)
    return _block_of(a, form[1], scope, lambda inner: a.body(form[2:], inner))


def _block_of(a: Analyzer, name: Any, scope: Scope, build: Callable[[Scope], ir.Node]) -> ir.Node:
    inner = scope.child()
    fn = scope.fn
    fn.loop_depth += 1
    info = ir.BlockInfo(name, fn, fn.loop_depth, False, a.t.fresh("r"))
    inner.blocks[name] = info
    try:
        body = build(inner)
    finally:
        fn.loop_depth -= 1
    return ir.Block(info, body)


def _return_to(a: Analyzer, name: Any, value_form: Any, scope: Scope, form: Any) -> ir.Node:
    info: ir.BlockInfo | None = scope.find("blocks", name)
    if info is None:
        raise a.error(f"return-from the unknown block {prin1_to_string(name) if name != () else 'NIL'}", form)
    value = a.analyze(value_form, scope) if value_form is not None else ir.Const(NIL)
    fn = scope.fn
    if info.fn is not fn:
        mode = "raise"
    elif info.is_function:
        mode = "return"
    elif fn.loop_depth == info.break_depth:
        mode = "break"
    else:
        mode = "raise"
    if mode == "raise":
        if info.tag is None:
            info.tag = ir.Var(Gensym("BLOCK-TAG"), info.fn, a.t.fresh("v"), "tag")
        _capture(info.tag, fn)
        info.raises = True
    elif mode == "break":
        info.breaks = True
    return ir.ReturnFrom(info, value, mode)


@special("RETURN-FROM")
def _return_from(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 2, "(return-from name [value])")
    return _return_to(a, form[1], form[2] if len(form) > 2 else None, scope, form)


@special("RETURN")
def _return(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 0, 1, "(return [value])")
    return _return_to(a, NIL, form[1] if len(form) > 1 else None, scope, form)


@special("FLET", "LABELS")
def _flet(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2 or type(form[1]) is not tuple:
        raise a.error(f"expected ({form[0].lower()} ((name lambda-list body...)...) body...)", form)
    inner = scope.child()
    defs = []
    for d in form[1]:
        if type(d) is not tuple or len(d) < 2 or not _is_sym(d[0]) or type(d[1]) is not tuple:
            raise a.error(f"expected a local function (name lambda-list body...), found {form_text(d)}", form)
        var = a.new_var(d[0], scope, "function")
        inner.funs[d[0]] = var
        defs.append((var, d))
    body_scope = inner if form[0] == "LABELS" else scope
    fns = []
    for var, d in defs:
        lam = a.make_lambda(d[1], d[2:], body_scope, f"({form[0]} {d[0]})", d[0])
        fns.append((var, lam))
    return ir.Labels(fns, a.body(form[2:], inner))


@special("MULTIPLE-VALUE-BIND")
def _mvbind(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 3 or type(form[1]) is not tuple:
        raise a.error("expected (multiple-value-bind (vars...) form body...)", form)
    value = a.analyze(form[2], scope)
    inner = scope.child()
    specials = a._declared_specials(form[3:])
    names = [a._binding(v, scope, inner, specials) for v in form[1]]
    return ir.MVBind(names, value, a.body(form[3:], inner))


@special("MULTIPLE-VALUE-LIST")
def _mvlist(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 1, "(multiple-value-list form)")
    return ir.MVList(a.analyze(form[1], scope))


@special("NTH-VALUE")
def _nth_value(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 2, "(nth-value n form)")
    return ir.Call("NTH", [a.analyze(form[1], scope), ir.MVList(a.analyze(form[2], scope))], True)


@special("MULTIPLE-VALUE-PROG1")
def _mvprog1(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return _prog1(a, ("PROG1",) + form[1:], scope)


@special("MULTIPLE-VALUE-SETQ")
def _mvsetq(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) != 3 or type(form[1]) is not tuple:
        raise a.error("expected (multiple-value-setq (vars...) form)", form)
    temps = [Gensym("V") for _ in form[1]]
    sets = [("SETQ", v, t) for v, t in zip(form[1], temps)]
    first = temps[0] if temps else NIL
    return a.analyze(("MULTIPLE-VALUE-BIND", tuple(temps), form[2], *sets, first), scope)


@special("VALUES")
def _values(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return ir.Values(a.args(form[1:], scope))


@special("UNWIND-PROTECT")
def _unwind_protect(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(unwind-protect form cleanup...)")
    return ir.UnwindProtect(a.analyze(form[1], scope), a.body(form[2:], scope))


@special("CATCH")
def _catch(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(catch tag body...)")
    return ir.Catch(a.analyze(form[1], scope), a.body(form[2:], scope))


@special("THROW")
def _throw(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 2, "(throw tag value)")
    return ir.Throw(a.analyze(form[1], scope), a.analyze(form[2], scope))


@special("FUNCALL")
def _funcall(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(funcall function args...)")
    fn = form[1]
    if type(fn) is tuple and len(fn) == 2 and fn[0] in ("FUNCTION", "QUOTE") and _is_sym(fn[1]) \
            and (fn[0] == "QUOTE" or scope.find("funs", fn[1]) is None):
        return a.call(fn[1], form[2:], scope, form)
    return ir.FCall(a.analyze(fn, scope), a.args(form[2:], scope))


@special("APPLY")
def _apply(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, None, "(apply function args... list)")
    fn = form[1]
    if type(fn) is tuple and len(fn) == 2 and fn[0] == "QUOTE" and _is_sym(fn[1]):
        fn = ("FUNCTION", fn[1])
    return ir.FCall(a.analyze(fn, scope), a.args(form[2:], scope), spread=True)


@special("AND")
def _and(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) == 1:
        return ir.Const("T")
    if len(form) == 2:
        return a.analyze(form[1], scope)
    return ir.And(a.args(form[1:], scope))


@special("OR")
def _or(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) == 1:
        return ir.Const(NIL)
    if len(form) == 2:
        return a.analyze(form[1], scope)
    return ir.Or(a.args(form[1:], scope))


@special("WHEN")
def _when(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(when test body...)")
    return ir.If(a.analyze(form[1], scope), a.body(form[2:], scope), ir.Const(NIL))


@special("UNLESS")
def _unless(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(unless test body...)")
    return ir.If(a.analyze(form[1], scope), ir.Const(NIL), a.body(form[2:], scope))


@special("COND")
def _cond(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    def build(clauses: tuple[Any, ...]) -> ir.Node:
        if not clauses:
            return ir.Const(NIL)
        c = clauses[0]
        if type(c) is not tuple or not c:
            raise a.error(f"expected a cond clause (test body...), found {form_text(c)}", form)
        if len(c) == 1:
            return ir.Or([a.analyze(c[0], scope), build(clauses[1:])])
        return ir.If(a.analyze(c[0], scope), a.body(c[1:], scope), build(clauses[1:]))

    return build(form[1:])


def _case_of(a: Analyzer, form: Any, scope: Scope, test: Callable[[Any, Any], Any]) -> ir.Node:
    """``case``/``typecase`` and their e- and c- forms: a cond on the key, evaluated once.

    TEST makes a clause's test of the key from the clause's head (None: the
    otherwise clause).
    """
    _arity(a, form, 1, None, f"({form[0].lower()} key clauses...)")
    key = Gensym("KEY")
    exhaustive = form[0] in ("ECASE", "CCASE", "ETYPECASE", "CTYPECASE")
    clauses = []
    for c in form[2:]:
        if type(c) is not tuple or not c:
            raise a.error(f"expected a clause (keys body...), found {form_text(c)}", form)
        check = "T" if c[0] in ("T", "OTHERWISE") and not exhaustive else test(key, c[0])
        clauses.append((check, *c[1:]) if len(c) > 1 else (check, NIL))
    if exhaustive:
        clauses.append(("T", ("ERROR", LispString(f"~s fell through {form[0]} expression"), key)))
    return a.analyze(("LET", ((key, form[1]),), ("COND", *clauses)), scope)


def _key_test(key: Any, keys: Any) -> Any:
    keylist = keys if type(keys) is tuple else (keys,)
    return ("MEMBER", key, ("QUOTE", keylist)) if len(keylist) != 1 else ("EQL", key, ("QUOTE", keylist[0]))


@special("CASE", "ECASE", "CCASE")
def _case(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return _case_of(a, form, scope, _key_test)


@special("TYPECASE", "ETYPECASE", "CTYPECASE")
def _typecase(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return _case_of(a, form, scope, lambda key, spec: ("TYPEP", key, ("QUOTE", spec)))


@special("PROG1")
def _prog1(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(prog1 first forms...)")
    tmp = Gensym("FIRST")
    return a.analyze(("LET", ((tmp, form[1]),), *form[2:], tmp), scope)


@special("PROG2")
def _prog2(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, None, "(prog2 first second forms...)")
    return a.analyze(("PROGN", form[1], ("PROG1", *form[2:])), scope)


@special("DEFUN")
def _defun(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 3 or type(form[2]) is not tuple:
        raise a.error("expected (defun name lambda-list body...)", form)
    name = form[1]
    if type(name) is tuple:
        raise a.error("defining a setf function is not supported", form)
    if type(name) is not str:
        raise a.error(f"expected a function name, found {form_text(name)}", form)
    if name in _SPECIAL or (name in BUILTINS and BUILTINS[name].standard and name not in a.t.shadowed):
        raise a.error(f"redefining the COMMON-LISP function {name} is not allowed (SBCL's package lock)", form)
    a.t.functions.add(name)
    lam = a.make_lambda(form[2], form[3:], scope, name, name, define=name)
    return ir.Defun(name, lam)


def _global_name(a: Analyzer, form: Any, what: str) -> str:
    if len(form) < 2 or type(form[1]) is not str or form[1].startswith(":") or form[1] == "T":
        raise a.error(f"expected ({form[0].lower()} name {what})", form)
    name: str = form[1]
    if name in REFUSED_VARIABLES:
        raise a.refuse(name, REFUSED_VARIABLES[name], form)
    if name in CONSTANTS:
        raise a.error(f"the constant {name} cannot be redefined", form)
    return name


@special("DEFSTRUCT")
def _defstruct(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2:
        raise a.error("expected (defstruct name slot...)", form)
    spec = form[1]
    name = spec[0] if type(spec) is tuple else spec
    if type(name) is not str:
        raise a.error(f"expected a structure name, found {form_text(name)}", form)
    options = {o[0] if type(o) is tuple else o: (o[1:] if type(o) is tuple else ())
               for o in (spec[1:] if type(spec) is tuple else ())}
    if ":INCLUDE" in options or ":TYPE" in options:
        raise a.error("defstruct :include and :type options are not supported", form)

    def option(key: str, default: Any) -> Any:
        values = options.get(key)
        return values[0] if values else default

    conc = option(":CONC-NAME", name + "-")
    conc = "" if conc == () else str(conc)
    slots = []
    for s in form[2:]:
        if type(s) is LispString:
            continue  # the documentation string
        slot, default = (s[0], s[1] if len(s) > 1 else NIL) if type(s) is tuple else (s, NIL)
        if type(slot) is not str:
            raise a.error(f"expected a slot name, found {form_text(slot)}", form)
        slots.append((slot, default))
    names = tuple(s for s, _ in slots)
    quoted = ("QUOTE", name)
    defs: list[Any] = []
    constructor = option(":CONSTRUCTOR", "MAKE-" + name)
    if constructor != ():
        params = ("&KEY", *((s, d) for s, d in slots))
        defs.append(("DEFUN", constructor, params, ("%MAKE-STRUCT", quoted, ("QUOTE", names), *names)))
    for i, slot in enumerate(names):
        reader = conc + slot
        a.t.accessors[reader] = (name, i)
        defs.append(("DEFUN", reader, ("OBJECT",), ("%STRUCT-REF", "OBJECT", quoted, i)))
    predicate = option(":PREDICATE", name + "-P")
    if predicate != ():
        defs.append(("DEFUN", predicate, ("OBJECT",), ("%STRUCT-P", "OBJECT", quoted)))
    copier = option(":COPIER", "COPY-" + name)
    if copier != ():
        defs.append(("DEFUN", copier, ("OBJECT",), ("%COPY-STRUCT", "OBJECT", quoted)))
    return a.analyze(("PROGN", *defs, quoted), scope)


@special("DEFVAR")
def _defvar(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 3, "(defvar name [value [doc]])")
    name = _global_name(a, form, "[value [doc]]")
    a.t.specials.add(name)
    if len(form) < 3:
        return ir.Const(name)
    # set only when unbound
    test = ir.Call("BOUNDP", [ir.Const(name)], True)
    return ir.Progn([ir.If(test, ir.Const(NIL), ir.GSetq(name, a.analyze(form[2], scope))), ir.Const(name)])


@special("DEFPARAMETER")
def _defparameter(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 3, "(defparameter name value [doc])")
    name = _global_name(a, form, "value [doc]")
    a.t.specials.add(name)
    return ir.Progn([ir.GSetq(name, a.analyze(form[2], scope)), ir.Const(name)])


@special("DEFCONSTANT")
def _defconstant(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 3, "(defconstant name value [doc])")
    name = _global_name(a, form, "value [doc]")
    node = ir.Progn([ir.GSetq(name, a.analyze(form[2], scope)), ir.Const(name)])
    a.t.constants.add(name)
    return node


@special(*PACKAGE_SETUP)
def _package_setup(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    raise a.refuse(form[0], "it changes packages, which only a top-level form may do (and there it is ignored)",
                   form)


@special("WITH-OUTPUT-TO-STRING")
def _with_output_to_string(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2 or type(form[1]) is not tuple or not form[1] or not _is_sym(form[1][0]):
        raise a.error("expected (with-output-to-string (var) body...)", form)
    var = form[1][0]
    return a.analyze(("LET", ((var, ("MAKE-STRING-OUTPUT-STREAM",)),), ("PROGN", *form[2:]),
                      ("GET-OUTPUT-STREAM-STRING", var)), scope)


@special("HANDLER-CASE")
def _handler_case(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(handler-case form clauses...)")
    clauses = []
    for c in form[2:]:
        if type(c) is not tuple or len(c) < 2 or type(c[1]) is not tuple:
            raise a.error(f"expected a handler clause (type (var) body...), found {form_text(c)}", form)
        if c[0] == ":NO-ERROR":
            raise a.error("handler-case :no-error clauses are not supported", form)
        inner = scope.child()
        var = None
        if c[1]:
            var = a.new_var(c[1][0], scope)
            inner.vars[c[1][0]] = var
        clauses.append((c[0], var, a.body(c[2:], inner)))
    return ir.HandlerCase(a.analyze(form[1], scope), clauses)


@special("IGNORE-ERRORS")
def _ignore_errors(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return ir.HandlerCase(a.body(form[1:], scope), [("ERROR", None, ir.Const(NIL))])


@special("ASSERT")
def _assert(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, None, "(assert test [places [datum args...]])")
    if len(form) > 3:
        signal = ("ERROR", *form[3:])
    else:
        signal = ("ERROR", LispString(f"The assertion {form_text(form[1])} failed."))
    return a.analyze(("UNLESS", form[1], signal), scope)


@special("CHECK-TYPE")
def _check_type(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 3, "(check-type place type [description])")
    msg = LispString(f"The value of {form_text(form[1])} is ~s, which is not of type {form_text(form[2])}.")
    return a.analyze(("UNLESS", ("TYPEP", form[1], ("QUOTE", form[2])), ("ERROR", msg, form[1])), scope)


@special("DESTRUCTURING-BIND")
def _destructuring_bind(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 3:
        raise a.error("expected (destructuring-bind lambda-list form body...)", form)
    pattern = form[1]
    if _is_sym(pattern):
        return a.analyze(("LET", ((pattern, form[2]),), *form[3:]), scope)
    if type(pattern) is tuple and not any(type(p) is tuple for p in _required_part(pattern)):
        # a flat lambda list: checked strictly, as a function's arguments are
        return a.analyze(("APPLY", ("FUNCTION", ("LAMBDA", pattern, *form[3:])), form[2]), scope)
    temp = Gensym("WHOLE")
    binds: list[Any] = [(temp, form[2])]
    _destructure(pattern, temp, binds)
    return a.analyze(("LET*", tuple(binds), *form[3:]), scope)


def _required_part(pattern: tuple[Any, ...]) -> list[Any]:
    out = []
    for p in pattern:
        if p in _LAMBDA_KEYWORDS:
            break
        out.append(p)
    return out


def _destructure(pattern: Any, value: Any, binds: list[Any]) -> None:
    """Bindings that take PATTERN (a tree of symbols) apart, leniently (missing parts are NIL)."""
    if _is_nil(pattern):
        return
    if _is_sym(pattern):
        binds.append((pattern, value))
        return
    if type(pattern) is Dotted:
        items, tail = pattern.items, pattern.tail
    elif type(pattern) is tuple:
        items, tail = pattern, NIL
    else:
        return
    cursor = value
    for i, p in enumerate(items):
        if p in ("&REST", "&BODY") and i + 1 < len(items):
            _destructure(items[i + 1], cursor, binds)
            return
        if p == "&OPTIONAL":
            continue
        cell = Gensym("PART")
        binds.append((cell, ("CAR", cursor)))
        _destructure(p, cell, binds)
        nxt = Gensym("REST")
        binds.append((nxt, ("CDR", cursor)))
        cursor = nxt
    if not _is_nil(tail):
        _destructure(tail, cursor, binds)


# setf and places ---------------------------------------------------------------------------

_ACCESSORS = {
    "CAR": "(SETF CAR)", "FIRST": "(SETF CAR)", "CDR": "(SETF CDR)", "REST": "(SETF CDR)",
    "AREF": "(SETF AREF)", "SVREF": "(SETF SVREF)", "ELT": "(SETF ELT)", "GETHASH": "(SETF GETHASH)",
    "NTH": "(SETF NTH)", "FILL-POINTER": "(SETF FILL-POINTER)",
}
_NTH_NAMES = ("SECOND", "THIRD", "FOURTH", "FIFTH", "SIXTH", "SEVENTH", "EIGHTH", "NINTH", "TENTH")


def _simple(x: Any) -> bool:
    return _is_sym(x) or type(x) in (int, LispString, Character) or _is_nil(x) or (
        type(x) is tuple and len(x) == 2 and x[0] == "QUOTE")


def _place(a: Analyzer, place: Any, scope: Scope) -> tuple[list[tuple[Any, Any]], Any, Callable[[Any], Any]]:
    """A place as (temporary bindings, the form that reads it, value -> the form that writes it)."""
    if _is_sym(place):
        return [], place, lambda v: ("SETQ", place, v)
    if type(place) is not tuple or not place or not _is_sym(place[0]):
        raise a.error(f"expected a place, found {form_text(place)}")
    head = place[0]
    if head == "THE" and len(place) == 3:
        return _place(a, place[2], scope)
    if head in _NTH_NAMES:
        return _place(a, ("NTH", _NTH_NAMES.index(head) + 1, place[1]), scope)
    if type(head) is str and len(head) > 3 and head[0] == "C" and head[-1] == "R" and \
            set(head[1:-1]) <= {"A", "D"} and head not in ("CAR", "CDR"):
        inner: Any = place[1]
        for c in reversed(head[2:-1]):
            inner = ("CAR" if c == "A" else "CDR", inner)
        return _place(a, ("CAR" if head[1] == "A" else "CDR", inner), scope)
    if head == "GETF":
        return _getf_place(a, place, scope)
    if head in ("CHAR", "SCHAR", "SUBSEQ", "SYMBOL-VALUE", "SYMBOL-FUNCTION", "FDEFINITION", "GET", "VALUES",
                "MACRO-FUNCTION"):
        why = refusal(f"(SETF {head})")
        if why is not None:
            raise a.refuse(f"(setf {head.lower()})", why, place)
        raise a.error(f"setf of ({head.lower()} ...) is not supported (strings are immutable here)"
                      if head in ("CHAR", "SCHAR") else f"setf of ({head.lower()} ...) is not supported", place)
    if head in a.t.accessors:
        type_name, index = a.t.accessors[head]
        obj = place[1] if len(place) == 2 else None
        if obj is None:
            raise a.error(f"expected ({head} object)", place)
        binds_s: list[tuple[Any, Any]] = []
        if not _simple(obj):
            g = Gensym("OBJECT")
            binds_s.append((g, obj))
            obj = g
        return binds_s, (head, obj), lambda v: ("%STRUCT-SET", obj, ("QUOTE", type_name), index, v)
    setter = _ACCESSORS.get(head)
    if setter is None:
        raise a.error(f"setf of ({form_text(head)} ...) is not supported", place)
    binds = []
    args = []
    for arg in place[1:]:
        if _simple(arg):
            args.append(arg)
        else:
            g = Gensym("PLACE")
            binds.append((g, arg))
            args.append(g)
    getter = (head, *args)
    if head == "GETHASH":
        return binds, getter, lambda v: (setter, *args, v)
    return binds, getter, lambda v: (setter, *args, v)


def _getf_place(a: Analyzer, place: Any, scope: Scope) -> tuple[list[tuple[Any, Any]], Any, Callable[[Any], Any]]:
    binds, getter, setter = _place(a, place[1], scope)
    key = Gensym("INDICATOR")
    binds = [*binds, (key, place[2])]
    default = place[3] if len(place) > 3 else NIL

    def write(v: Any) -> Any:
        new = Gensym("NEW")
        return ("LET", ((new, v),), setter(("%PUTF", getter, key, new)), new)

    return binds, ("GETF", getter, key, default), write


def _with_binds(binds: list[tuple[Any, Any]], body: Any) -> Any:
    return ("LET*", tuple(binds), body) if binds else body


@special("SETF")
def _setf(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) % 2 != 1:
        raise a.error("expected (setf place value ...) with an even number of arguments", form)
    out = []
    for i in range(1, len(form), 2):
        place, value = form[i], form[i + 1]
        if _is_sym(place):
            out.append(_assign(a, place, a.analyze(value, scope), scope, form))
            continue
        binds, _, setter = _place(a, place, scope)
        out.append(a.analyze(_with_binds(binds, setter(value)), scope))
    return out[0] if len(out) == 1 else ir.Progn(out) if out else ir.Const(NIL)


@special("PSETF", "PSETQ")
def _psetf(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) % 2 != 1:
        raise a.error(f"expected ({form[0].lower()} place value ...) with an even number of arguments", form)
    temps = []
    sets = []
    for i in range(1, len(form), 2):
        g = Gensym("NEW")
        temps.append((g, form[i + 1]))
        sets.append(("SETF", form[i], g))
    return a.analyze(("LET", tuple(temps), *sets, NIL), scope)


def _modify(a: Analyzer, place: Any, scope: Scope, update: Callable[[Any], Any],
            before: list[tuple[Any, Any]] | None = None) -> ir.Node:
    binds, getter, setter = _place(a, place, scope)
    return a.analyze(_with_binds((before or []) + binds, setter(update(getter))), scope)


@special("INCF", "DECF")
def _incf(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 2, f"({form[0].lower()} place [delta])")
    op = "+" if form[0] == "INCF" else "-"
    delta = form[2] if len(form) > 2 else 1
    before: list[tuple[Any, Any]] = []
    if not _simple(delta):
        g = Gensym("DELTA")
        before.append((g, delta))
        delta = g
    if _is_sym(form[1]) or not before:
        return _modify(a, form[1], scope, lambda get: (op, get, delta), before)
    # the delta is evaluated after the place's subforms
    binds, getter, setter = _place(a, form[1], scope)
    return a.analyze(_with_binds(binds + before, setter((op, getter, delta))), scope)


@special("PUSH")
def _push(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, 2, "(push item place)")
    item = form[1]
    before = []
    if not _simple(item):
        g = Gensym("ITEM")
        before.append((g, item))
        item = g
    return _modify(a, form[2], scope, lambda get: ("CONS", item, get), before)


@special("PUSHNEW")
def _pushnew(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 2, None, "(pushnew item place [:test f] [:key f])")
    g = Gensym("ITEM")
    return _modify(a, form[2], scope, lambda get: ("ADJOIN", g, get, *form[3:]), [(g, form[1])])


@special("POP")
def _pop(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 1, "(pop place)")
    binds, getter, setter = _place(a, form[1], scope)
    head = Gensym("LIST")
    return a.analyze(_with_binds(binds + [(head, getter)], ("PROG1", ("CAR", head), setter(("CDR", head)))), scope)


@special("ROTATEF", "SHIFTF")
def _rotatef(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    places = list(form[1:]) if form[0] == "ROTATEF" else list(form[1:-1])
    if form[0] == "SHIFTF" and len(form) < 3:
        raise a.error("expected (shiftf place... value)", form)
    binds: list[tuple[Any, Any]] = []
    getters = []
    setters = []
    for p in places:
        b, g, s = _place(a, p, scope)
        binds += b
        getters.append(g)
        setters.append(s)
    values = [Gensym("V") for _ in places]
    binds += list(zip(values, getters))
    if form[0] == "ROTATEF":
        news = values[1:] + values[:1]
        body: list[Any] = [s(v) for s, v in zip(setters, news)]
        body.append(NIL)
    else:
        news = values[1:] + [form[-1]]
        body = [s(v) for s, v in zip(setters, news)]
        body.append(values[0] if values else NIL)
    return a.analyze(("LET*", tuple(binds), *body), scope)


# quasiquote ------------------------------------------------------------------------------------

@special("QUASIQUOTE")
def _quasiquote(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    _arity(a, form, 1, 1, "`form")
    return a.analyze(_qq(a, form[1], 1), scope)


def _qq(a: Analyzer, x: Any, depth: int) -> Any:
    t = type(x)
    if t is tuple and x:
        if x[0] == "UNQUOTE" and len(x) == 2:
            return x[1] if depth == 1 else ("LIST", ("QUOTE", "UNQUOTE"), _qq(a, x[1], depth - 1))
        if x[0] == "UNQUOTE-SPLICING" and len(x) == 2 and depth == 1:
            raise a.error(",@ outside a list", x)
        if x[0] == "QUASIQUOTE" and len(x) == 2:
            return ("LIST", ("QUOTE", "QUASIQUOTE"), _qq(a, x[1], depth + 1))
        return _qq_list(a, list(x), NIL, depth)
    if t is Dotted:
        return _qq_list(a, list(x.items), x.tail, depth)
    if t is VectorLiteral:
        return ("APPLY", ("FUNCTION", "VECTOR"), _qq_list(a, list(x.items), NIL, depth))
    if t is str or t is Gensym or (t is tuple and not x):
        return ("QUOTE", x)
    return x


def _qq_list(a: Analyzer, items: list[Any], tail: Any, depth: int) -> Any:
    segments: list[Any] = []
    pending: list[Any] = []
    i = 0
    while i < len(items):
        e = items[i]
        # `(a . ,b) reads as (a UNQUOTE b): an unquote in the tail
        if e == "UNQUOTE" and i == len(items) - 2 and depth == 1:
            tail = ("UNQUOTE", items[i + 1])
            break
        if type(e) is tuple and len(e) == 2 and e[0] == "UNQUOTE-SPLICING" and depth == 1:
            if pending:
                segments.append(("LIST", *pending))
                pending = []
            segments.append(("COPY-LIST", e[1]))
            i += 1
            continue
        pending.append(_qq(a, e, depth))
        i += 1
    if _is_nil(tail):
        tail_form: Any = NIL
    elif type(tail) is tuple and len(tail) == 2 and tail[0] == "UNQUOTE" and depth == 1:
        tail_form = tail[1]
    else:
        tail_form = _qq(a, tail, depth)
    if pending:
        if _is_nil(tail_form):
            segments.append(("LIST", *pending))
        else:
            segments.append(("LIST*", *pending, tail_form))
            tail_form = NIL
    if not segments:
        return tail_form
    if len(segments) == 1 and _is_nil(tail_form):
        seg = segments[0]
        return seg[1] if seg[0] == "COPY-LIST" else seg
    parts = list(segments)
    if not _is_nil(tail_form):
        parts.append(tail_form)
    else:
        last = parts[-1]
        if last[0] == "COPY-LIST":
            parts[-1] = last[1]  # the last spliced list is shared, as append shares it
    return ("APPEND", *parts)


# loops ------------------------------------------------------------------------------------------

def _loop_block(a: Analyzer, scope: Scope, name: Any) -> tuple[Scope, ir.BlockInfo]:
    inner = scope.child()
    fn = scope.fn
    info = ir.BlockInfo(name, fn, fn.loop_depth + 1, False, a.t.fresh("r"))
    inner.blocks[name] = info
    return inner, info


@special("DOTIMES")
def _dotimes(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2 or type(form[1]) is not tuple or not 2 <= len(form[1]) <= 3:
        raise a.error("expected (dotimes (var count [result]) body...)", form)
    var_name, count = form[1][0], form[1][1]
    count_node = a.analyze(count, scope)
    inner, info = _loop_block(a, scope, NIL)
    var = a.new_var(var_name, inner)
    var.assigned = True  # SBCL's dotimes steps one binding: closures see its last value
    inner.vars[var_name] = var
    limit = ir.Var(Gensym("COUNT"), scope.fn, a.t.fresh("v"))
    scope.fn.loop_depth += 1
    try:
        body = a.body(form[2:], inner)
    finally:
        scope.fn.loop_depth -= 1
    result = a.analyze(form[1][2], inner) if len(form[1]) > 2 else ir.Const(NIL)
    driver = ir.RangeDriver(var, ir.Const(0), ir.Ref(limit), ir.Const(1), "<")
    return ir.Loop(info, [(limit, count_node), (var, ir.Const(0))], [(driver, [])], [body], [], result, None)


@special("DOLIST")
def _dolist(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 2 or type(form[1]) is not tuple or not 2 <= len(form[1]) <= 3:
        raise a.error("expected (dolist (var list [result]) body...)", form)
    var_name, items = form[1][0], form[1][1]
    items_node = a.analyze(items, scope)
    inner, info = _loop_block(a, scope, NIL)
    var = a.new_var(var_name, inner)
    inner.vars[var_name] = var
    cursor = ir.Var(Gensym("TAIL"), scope.fn, a.t.fresh("v"))
    scope.fn.loop_depth += 1
    try:
        body = a.body(form[2:], inner)
    finally:
        scope.fn.loop_depth -= 1
    if len(form[1]) > 2:
        result: ir.Node = ir.Progn([ir.Setq(var, ir.Const(NIL)), a.analyze(form[1][2], inner)])
        var.assigned = True
    else:
        result = ir.Const(NIL)
    driver = ir.ListDriver(var, items_node, False, None, cursor, rebind=True)
    return ir.Loop(info, [(var, ir.Const(NIL))], [(driver, [])], [body], [], result, None)


@special("DO", "DO*")
def _do(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    if len(form) < 3 or type(form[1]) is not tuple or type(form[2]) is not tuple or not form[2]:
        raise a.error(f"expected ({form[0].lower()} ((var init [step])...) (end-test result...) body...)", form)
    sequential = form[0] == "DO*"
    inner, info = _loop_block(a, scope, NIL)
    specials = a._declared_specials(form[3:])
    binds: list[tuple[ir.Var | str, ir.Node, Any]] = []
    for spec in form[1]:
        if _is_sym(spec):
            name, init, step = spec, None, None
        elif type(spec) is tuple and 1 <= len(spec) <= 3:
            name, init, step = spec[0], spec[1] if len(spec) > 1 else None, spec[2] if len(spec) > 2 else None
        else:
            raise a.error(f"expected a do binding (var [init [step]]), found {form_text(spec)}", form)
        init_node = a.analyze(init, inner if sequential else scope) if init is not None else ir.Const(NIL)
        target = a._binding(name, scope, inner, specials)
        binds.append((target, init_node, step))
    scope.fn.loop_depth += 1
    try:
        steps = []
        for target, init_node, step in binds:
            step_node = a.analyze(step, inner) if step is not None else None
            if step_node is not None and isinstance(target, ir.Var):
                target.assigned = True
            steps.append((target, init_node, step_node))
        end = a.analyze(form[2][0], inner)
        body = a.body(form[3:], inner)
    finally:
        scope.fn.loop_depth -= 1
    result = a.body(form[2][1:], inner)
    return ir.Do(info, steps, sequential, end, result, body)


@special("LOOP")
def _loop(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    from .loop import analyze_loop

    return analyze_loop(a, form, scope)


@special("LOOP-FINISH")
def _loop_finish(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    from .loop import LOOP_FINISH

    _arity(a, form, 0, 0, "(loop-finish)")
    info: ir.BlockInfo | None = scope.find("blocks", LOOP_FINISH)
    if info is None:
        raise a.error("loop-finish outside a loop", form)
    if info.fn is not scope.fn or scope.fn.loop_depth != info.break_depth:
        raise a.error("loop-finish inside a nested loop or a closure of its loop is not supported", form)
    return ir.BreakIf(ir.Const("T"), False)


@special("%PUTF")
def _putf(a: Analyzer, form: Any, scope: Scope) -> ir.Node:
    return ir.Call("%PUTF", a.args(form[1:], scope), True)
