"""From forms to a model: find SHOP2 definitions in Lisp programs and check them.

Example files are Lisp programs: a ``defdomain`` may sit inside a ``defun`` or a
``let``, problems may be built with ``make-problem`` and quoted lists, files may
start with ``in-package``.  We walk every form looking for the defining forms,
wherever they are, and never evaluate anything else.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ShopDomainError, ShopSyntaxError
from .include_paths import computed_include
from .lisp import LispError, LispProgram, LispSandboxError
from .model import INOP, Axiom, Domain, Method, MethodBranch, Operator, Problem, head_name, process_task_list
from .reader import SourceText, read_all
from .terms import Dotted, SingleFloat, Term, format_term, is_var, term_variables
from .unify import walk

__all__ = ["Library", "read_library", "read_domain", "read_problems", "read_file", "load_source", "Warn"]

Warn = Callable[[ShopSyntaxError], None]
"""Where a lenient reading reports what SHOP2 accepts but looks wrong (file, line and column in the error)."""

_gensym = itertools.count(1)

_LENIENT_HINT = " (SHOP2 itself fails only if planning reaches this call)"

_DEFINERS = {"DEFDOMAIN", "DEFPROBLEM", "MAKE-PROBLEM", "DEF-PROBLEM-SET", "MAKE-PROBLEM-SET"}
#: Top-level Lisp definitions of a domain or problem file that the planner's Lisp runs (as SHOP2's load does).
_LISP_DEFINERS = {"DEFUN", "DEFPARAMETER", "DEFVAR", "DEFCONSTANT", "DEFSTRUCT"}


@dataclass
class Library:
    """Everything defined by a set of files: domains, problems, problem sets."""

    domains: dict[str, Domain] = field(default_factory=dict)
    problems: dict[str, Problem] = field(default_factory=dict)
    problem_sets: dict[str, list[str]] = field(default_factory=dict)
    defuns: set[str] = field(default_factory=set)
    last_domain: str | None = None
    lisp: LispProgram = field(default_factory=LispProgram)
    """The Lisp of every file read into the library (companion files, top-level defuns ...),
    shared by its domains as SHOP2's one Lisp image shares it."""

    def load_lisp(self, path: str | os.PathLike[str]) -> None:
        """Load a companion Lisp file (functions and parameters) as SHOP2's ``load`` would,
        before the domains that use it; errors name the file, line and column."""
        try:
            self.lisp.load_file(Path(path))
        except OSError as exc:
            raise ShopSyntaxError(f"cannot read Lisp file: {exc.strerror}", str(path)) from exc


class _Checks:
    """What a reading does with a static-check finding: nothing (``check=False``), warn, or raise."""

    def __init__(self, check: bool, warn: Warn | None) -> None:
        self.check = check
        self.warn = warn

    def report(self, err: ShopSyntaxError) -> None:
        if not self.check:
            return
        if self.warn is None:
            raise err
        self.warn(err)


def _source_of(source: str | os.PathLike[str]) -> tuple[str, str]:
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "(" not in source):
        path = Path(source)
        try:
            return path.read_text(encoding="utf-8", errors="replace"), str(path)
        except OSError as exc:
            raise ShopSyntaxError(f"cannot read file: {exc.strerror}", str(path)) from exc
    return str(source), "<string>"


def load_source(source: str | os.PathLike[str], library: Library | None = None,
                check: bool = True, warn: Warn | None = None, lisp: bool = True) -> Library:
    """Read the definitions of SOURCE (a path, or text holding a form) into LIBRARY.

    The static checks (undefined tasks, arities, odd method bodies ...) find
    what SHOP2 accepts but would stumble on: with ``check`` they are errors,
    or, given ``warn``, reported to it while the file is read as SHOP2 reads
    it; ``check=False`` skips them.  Top-level ``defun``, ``defparameter``,
    ``defvar``, ``defconstant`` and ``defstruct`` forms go to the library's
    Lisp, unless ``lisp`` is false (a problem the workstation wrote holds none).
    """
    text, filename = _source_of(source)
    src = read_all(text, filename)
    lib = library if library is not None else Library()
    checks = _Checks(check, warn)
    definitions: list[Any] = []
    for form in src.forms:
        if lisp:
            _lisp_definitions(form, definitions)
        _walk(form, src, lib, checks)
    _load_definitions(lib, definitions, src, checks)
    return lib


def read_library(sources: Iterable[str | os.PathLike[str]], check: bool = True, warn: Warn | None = None,
                 lisp_files: Iterable[str | os.PathLike[str]] = ()) -> Library:
    """The library of SOURCES, read in order after the companion LISP_FILES."""
    lib = Library()
    for path in lisp_files:
        lib.load_lisp(path)
    for s in sources:
        load_source(s, lib, check, warn)
    return lib


def read_file(source: str | os.PathLike[str], check: bool = True,
              warn: Warn | None = None) -> tuple[Domain | None, dict[str, Problem]]:
    """A file holding a domain and/or problems: (last domain or None, problems)."""
    lib = load_source(source, check=check, warn=warn)
    dom = lib.domains.get(lib.last_domain) if lib.last_domain else None
    return dom, lib.problems


def read_domain(source: str | os.PathLike[str], name: str | None = None, check: bool = True,
                warn: Warn | None = None) -> Domain:
    """The domain defined in SOURCE (the last one, or the one called NAME)."""
    text, filename = _source_of(source)
    lib = load_source(source, check=check, warn=warn)
    if not lib.domains:
        raise ShopSyntaxError("no defdomain form found", filename, 1, 1)
    if name is not None:
        try:
            return lib.domains[name.upper()]
        except KeyError:
            raise ShopSyntaxError(f"no domain named {name.upper()}; found {', '.join(lib.domains)}",
                                  filename) from None
    assert lib.last_domain is not None
    return lib.domains[lib.last_domain]


def read_problems(source: str | os.PathLike[str]) -> dict[str, Problem]:
    """Problems defined in SOURCE, by upper-case name, in file order."""
    return load_source(source, check=False, lisp=False).problems


# -- walking programs ----------------------------------------------------------------

def _unquote(x: Any) -> Any:
    while type(x) is tuple and len(x) == 2 and x[0] in ("QUOTE", "QUASIQUOTE"):
        x = x[1]
    return x


def _defines_shop(form: Any) -> bool:
    """True if FORM holds a SHOP2 definer (a ``defun`` that builds a domain is the loader's, not Lisp's)."""
    if type(form) is not tuple:
        return False
    if form and form[0] in _DEFINERS:
        return True
    return any(_defines_shop(e) for e in form)


def _lisp_definitions(form: Any, out: list[Any]) -> None:
    """Collect FORM into OUT if it is a top-level Lisp definition (inside progn/eval-when too)."""
    if type(form) is not tuple or not form:
        return
    head = form[0]
    if head == "PROGN" or (head == "EVAL-WHEN" and len(form) > 1):
        for sub in form[1 if head == "PROGN" else 2:]:
            _lisp_definitions(sub, out)
    elif head in _LISP_DEFINERS and not _defines_shop(form):
        out.append(form)


def _load_definitions(lib: Library, forms: list[Any], src: SourceText, checks: _Checks) -> None:
    """Compile a file's Lisp definitions into the library's program.

    The sandbox's refusals are errors.  Lisp we cannot run (an unsupported
    form) is a static-check finding: SHOP2 would load the file, and only a
    call of that function fails, so a lenient reading warns and goes on.
    """
    for form in forms:
        try:
            lib.lisp.load_forms([form], src)
        except LispSandboxError:
            raise
        except LispError as exc:
            checks.report(src.error(f"Lisp definition not loaded: {exc.reason}", form, cls=ShopDomainError))


def _walk(form: Any, src: SourceText, lib: Library, checks: _Checks) -> None:
    stack = [form]
    while stack:
        f = stack.pop()
        if type(f) is not tuple or not f:
            continue
        head = f[0]
        if head == "QUOTE":
            continue
        if head in _DEFINERS:
            _define(f, src, lib, checks)
            continue
        if head == "DEFUN" and len(f) > 1 and type(f[1]) is str:
            lib.defuns.add(f[1])
        for sub in reversed(f[1:]):
            if type(sub) is tuple:
                stack.append(sub)


def _define(f: tuple[Any, ...], src: SourceText, lib: Library, checks: _Checks) -> None:
    head = f[0]
    if head == "DEFDOMAIN":
        dom = _parse_domain(f, src, checks)
        dom.lisp = lib.lisp
        lib.domains[dom.name] = dom
        lib.last_domain = dom.name
    elif head == "DEFPROBLEM":
        args = f[1:]
        if len(args) not in (3, 4):
            raise src.error(f"defproblem takes a name, an optional domain, a state and tasks; "
                            f"found {len(args)} arguments", f, cls=ShopDomainError)
        name = _name(args[0], src, f)
        dname = _name(args[1], src, f) if len(args) == 4 else None
        _add_problem(lib, src, f, name, dname, args[-2], args[-1])
    elif head == "MAKE-PROBLEM":
        margs = tuple(_unquote(a) for a in f[1:])
        if len(margs) not in (3, 4):
            raise src.error(f"make-problem takes a name, an optional domain, a state and tasks; "
                            f"found {len(margs)} arguments", f, cls=ShopDomainError)
        name = _name(margs[0], src, f)
        dname = _name(margs[1], src, f) if len(margs) == 4 else None
        _add_problem(lib, src, f, name, dname, margs[-2], margs[-1])
    elif head in ("DEF-PROBLEM-SET", "MAKE-PROBLEM-SET"):
        if len(f) != 3:
            raise src.error("def-problem-set takes a name and a list of problems", f, cls=ShopDomainError)
        names = _unquote(f[2])
        lib.problem_sets[_name(_unquote(f[1]), src, f)] = [str(n) for n in names]


def _name(x: Any, src: SourceText, f: Any) -> str:
    x = _unquote(x)
    if type(x) is tuple and x:
        x = x[0]
    if type(x) is not str:
        raise src.error(f"expected a name, found {format_term(x)}", f, cls=ShopDomainError)
    return x


def _add_problem(lib: Library, src: SourceText, f: Any, name: str, dom: str | None,
                 state: Any, tasks: Any) -> None:
    state = _unquote(state)
    tasks = _unquote(tasks)
    if type(state) is not tuple:
        raise src.error(f"problem {name}: the state must be a list of atoms, found {format_term(state)}",
                        f, cls=ShopDomainError)
    for atom in state:
        if type(atom) is not tuple or not atom or type(atom[0]) is not str:
            raise src.error(f"problem {name}: a state fact must be a list headed by a symbol, "
                            f"found {format_term(atom)}", atom if type(atom) is tuple else f,
                            default=src.where(f), cls=ShopDomainError)
    if type(tasks) is not tuple:
        raise src.error(f"problem {name}: the tasks must be a list, found {format_term(tasks)}",
                        f, cls=ShopDomainError)
    lib.problems[name] = Problem(name, dom, tuple(state), process_task_list(tasks), src.filename)


# -- domains -----------------------------------------------------------------------------

def _parse_domain(f: tuple[Any, ...], src: SourceText, checks: _Checks) -> Domain:
    if len(f) != 3:
        raise src.error(f"defdomain takes a name and a list of items; found {len(f) - 1} arguments",
                        f, cls=ShopDomainError)
    name = _name(f[1], src, f)
    items = f[2]
    if type(items) is not tuple:
        raise src.error("defdomain: expected a list of :operator/:method/:- items", f, cls=ShopDomainError)
    dom = Domain(name, source=src.filename)
    dom.operators[INOP] = Operator((INOP,), (), (), (), 0)
    sourced = _expand_includes(items, src, f, 0)
    for item, src in sourced:
        if type(item) is not tuple or not item:
            raise src.error(f"domain {name}: expected an :operator, :method or :- item, found "
                            f"{format_term(item)}", f, cls=ShopDomainError)
        kind = item[0]
        if kind == ":OPERATOR":
            op = _parse_operator(item, src)
            if op.name in dom.operators and op.name != INOP:
                raise src.error(f"there is more than one operator named {op.name}", item,
                                cls=ShopDomainError)
            dom.operators[op.name] = op
        elif kind == ":METHOD":
            m = _parse_method(item, src, checks)
            dom.methods.setdefault(m.name, []).append(m)
        elif kind == ":-":
            ax = _parse_axiom(item, src)
            dom.axioms.setdefault(str(ax.head[0]), []).append(ax)
        else:
            raise src.error(f"expected :operator, :method or :- in domain {name}, found {format_term(kind)}",
                            item, cls=ShopDomainError)
    if checks.check:
        _check_domain(dom, sourced, checks)
    return dom


#: How deep (:include ...) items may nest (a file that includes itself stops here).
_INCLUDE_DEPTH = 16


def _expand_includes(items: tuple[Any, ...], src: SourceText, f: Any, depth: int) -> list[tuple[Any, SourceText]]:
    """The domain's items, each with the text it was read from; ``(:include NAME [FILE])`` items
    replaced by the items of domain NAME in FILE (default ``name.lisp``), found beside the including
    file or in the current directory, as SHOP2 does."""
    out: list[tuple[Any, SourceText]] = []
    for item in items:
        if type(item) is not tuple or not item or item[0] != ":INCLUDE":
            out.append((item, src))
            continue
        item = computed_include(item, src)  # (:include NAME #.(merge-pathnames ...)): the path it names
        if len(item) not in (2, 3) or type(item[1]) is not str or (len(item) == 3 and not isinstance(item[2], str)):
            raise src.error(f"expected (:include DOMAIN-NAME [\"file\"]), found {format_term(item)}", item,
                            cls=ShopDomainError)
        if depth >= _INCLUDE_DEPTH:
            raise src.error(f":include nested more than {_INCLUDE_DEPTH} deep (does a file include itself?)",
                            item, cls=ShopDomainError)
        wanted = item[1]
        rel = Path(str(item[2]) if len(item) == 3 else wanted.lower() + ".lisp")
        here = Path(src.filename).parent if src.filename != "<string>" else Path.cwd()
        path = next((p for p in (here / rel, Path.cwd() / rel, rel) if p.is_file()), None)
        if path is None:
            raise src.error(f":include of domain {wanted}: no file {rel} beside {src.filename} or in the "
                            f"current directory", item, cls=ShopDomainError)
        text, filename = _source_of(path)
        inner = read_all(text, filename)
        found = next((g for g in inner.forms if type(g) is tuple and len(g) == 3 and g[0] == "DEFDOMAIN"
                      and _name(g[1], inner, g) == wanted and type(g[2]) is tuple), None)
        if found is None:
            raise src.error(f":include: expected a defdomain {wanted} in {filename}, found none", item,
                            cls=ShopDomainError)
        out.extend(_expand_includes(found[2], inner, found, depth + 1))
    return out


def _head(item: tuple[Any, ...], src: SourceText, what: str) -> Any:
    """ITEM's head: a list headed by a symbol, or (for a rest variable) a dotted list so headed."""
    fixed = item[1].items if len(item) > 1 and type(item[1]) is Dotted else item[1] if len(item) > 1 else None
    if type(fixed) is not tuple or not fixed or type(fixed[0]) is not str:
        raise src.error(f"{what}: expected a head like (name ?arg ...), found "
                        f"{format_term(item[1]) if len(item) > 1 else 'nothing'}", item,
                        cls=ShopDomainError)
    return item[1]


def _uniquify_anonymous(x: Any) -> Any:
    t = type(x)
    if t is str and x.startswith("?_"):
        return f"{x}#A{next(_gensym)}"
    if t is tuple:
        return tuple(_uniquify_anonymous(e) for e in x)
    if t is Dotted:
        return Dotted(_uniquify_anonymous(x.items), _uniquify_anonymous(x.tail))
    return x


def process_pre(pre: Any) -> Any:
    """Give FORALL's variables fresh names, as SHOP2 does when it reads a domain."""
    if type(pre) is not tuple or not pre:
        return pre
    head = pre[0]
    if type(head) is tuple:
        return tuple(process_pre(p) for p in pre)
    if head == "FORALL" and len(pre) == 4 and type(pre[1]) is tuple:
        ren: dict[str, Term] = {v: f"{v}#F{next(_gensym)}" for v in pre[1] if is_var(v)}
        return ("FORALL", tuple(ren.get(v, v) for v in pre[1]),
                process_pre(walk(pre[2], ren)), process_pre(walk(pre[3], ren)))
    if head in ("OR", "IMPLY", ":FIRST", "AND", "NOT"):
        return (head,) + tuple(process_pre(p) for p in pre[1:])
    return pre


def _parse_operator(item: tuple[Any, ...], src: SourceText) -> Operator:
    head = _head(item, src, ":operator")
    name = head_name(head)
    if not name.startswith("!"):
        raise src.error(f"operator name must start with '!': found {name}", head, default=src.where(item),
                        cls=ShopDomainError)
    orig = item
    item = _uniquify_anonymous(item)
    head = item[1]
    n = len(item)
    one = SingleFloat(1.0)
    if n == 4:
        pre, dels, adds, cost = (), item[2], item[3], one
    elif n == 5 and type(item[4]) in (int, float, SingleFloat):
        pre, dels, adds, cost = (), item[2], item[3], item[4]
    elif n == 5:
        pre, dels, adds, cost = item[2], item[3], item[4], one
    elif n == 6:
        pre, dels, adds, cost = item[2], item[3], item[4], item[5]
    else:
        raise src.error(f"operator {name}: expected (:operator head precondition deletes adds [cost]), "
                        f"found {n - 1} parts", orig, cls=ShopDomainError)
    return Operator(head, process_pre(pre), process_pre(dels), process_pre(adds), cost)


def _contains_symbol(x: Any, sym: str) -> bool:
    if x == sym:
        return True
    if type(x) is tuple:
        return any(_contains_symbol(e, sym) for e in x)
    if type(x) is Dotted:
        return _contains_symbol(x.items, sym) or _contains_symbol(x.tail, sym)
    return False


def _parse_method(item: tuple[Any, ...], src: SourceText, checks: _Checks) -> Method:
    head = _head(item, src, ":method")
    name = head_name(head)
    if name.startswith("!"):
        raise src.error(f"method name must not start with '!' (that marks an operator): {name}",
                        head, cls=ShopDomainError)
    orig = item
    item = _uniquify_anonymous(item)
    tail = list(item[2:])
    branches: list[MethodBranch] = []
    counter = 0
    while tail:
        if type(tail[0]) is str and not is_var(tail[0]):
            label = tail.pop(0)
        else:
            label = f"{name}{counter}--"
        if len(tail) < 2:
            # SHOP2 reads a lone last element as a precondition with an empty task list
            checks.report(src.error(f"method {name}: branch {counter + 1} needs a precondition and a task list, "
                                    f"found one element (SHOP2 reads it with an empty task list)", orig,
                                    cls=ShopDomainError))
            tail += [()] * (2 - len(tail))
        pre = tail.pop(0)
        net = tail.pop(0)
        evaluate = False
        if type(net) is tuple and net and net[0] in ("QUOTE", "QUASIQUOTE"):
            net = net[1]
        elif _contains_symbol(net, "CALL"):
            evaluate = True
        if type(net) is not tuple and type(net) is not Dotted:  # Dotted: one task with a rest, (name . ?args)
            raise src.error(f"method {name}: expected a task list, found {format_term(net)}",
                            orig, cls=ShopDomainError)
        branches.append(MethodBranch(label, process_pre(pre), process_task_list(net), evaluate))
        counter += 1
    return Method(head, branches)


def _parse_axiom(item: tuple[Any, ...], src: SourceText) -> Axiom:
    head = _head(item, src, ":-")
    item = _uniquify_anonymous(item)
    head = item[1]
    tail = list(item[2:])
    branches: list[tuple[str, Any]] = []
    counter = 0
    while tail:
        counter += 1
        if type(tail[0]) is tuple:
            branches.append((f"{head[0]}{counter}--", process_pre(tail.pop(0))))
        else:
            label = tail.pop(0)
            if not tail:
                raise src.error(f"axiom {head[0]}: branch {label} has no body", item, cls=ShopDomainError)
            branches.append((str(label), process_pre(tail.pop(0))))
    if not branches:
        branches.append((f"{head[0]}1--", ()))
    return Axiom(head, branches)


# -- static checks ---------------------------------------------------------------------

def _net_tasks(net: Any) -> list[Any]:
    if type(net) is Dotted and net.items[:1] == (":TASK",):
        return [net]
    if type(net) is not tuple or not net:
        return []
    if net[0] == ":TASK":
        return [net]
    if net[0] in (":ORDERED", ":UNORDERED"):
        out: list[Any] = []
        for sub in net[1:]:
            out.extend(_net_tasks(sub))
        return out
    return []


def _check_domain(dom: Domain, sourced: list[tuple[Any, SourceText]], checks: _Checks) -> None:
    """Report what SHOP2 would only stumble on while planning, with a position."""
    method_items = [(it, s) for it, s in sourced if type(it) is tuple and it and it[0] == ":METHOD"]
    unchecked = {name: list(ms) for name, ms in dom.methods.items()}  # each name's methods in file order
    for item, src in method_items:
        m = unchecked[head_name(item[1])].pop(0)
        for b in m.branches:
            for t in _net_tasks(b.tasks):
                fixed = t.items if type(t) is Dotted else t  # a dotted task: its fixed part
                body = fixed[2:] if len(fixed) > 1 and fixed[1] == ":IMMEDIATE" else fixed[1:]
                if not body or type(body[0]) is not str or is_var(body[0]):
                    continue
                tname = body[0]
                where = _find_node(item, tname) or item
                if tname.startswith("!"):
                    op = dom.operators.get(tname)
                    if op is None:
                        checks.report(src.error(
                            f"method {m.name} calls operator {tname}, which no :operator defines{_LENIENT_HINT}",
                            where, default=src.where(item), cls=ShopDomainError))
                    elif _arity_differs(len(body) - 1, type(t) is Dotted, op):
                        least = "at least " if op.rest else ""
                        given = f"{len(body) - 1} or more" if type(t) is Dotted else f"{len(body) - 1}"
                        checks.report(src.error(
                            f"method {m.name} calls operator {tname} with {given} arguments; "
                            f"it takes {least}{op.arity}", where, default=src.where(item), cls=ShopDomainError))
                elif tname not in dom.methods:
                    hint = ""
                    if "!" + tname in dom.operators:
                        hint = f" (did you mean the operator !{tname}?)"
                    checks.report(src.error(
                        f"method {m.name} calls task {tname}, which no method or operator defines"
                        f"{hint}{_LENIENT_HINT}", where, default=src.where(item), cls=ShopDomainError))
    op_items = [(it, s) for it, s in sourced if type(it) is tuple and it and it[0] == ":OPERATOR"]
    for item, src in op_items:
        op = dom.operators.get(head_name(item[1])) if type(item[1]) in (tuple, Dotted) else None
        if op is None:
            continue
        known = set(term_variables((op.head, op.pre)))
        adds = op.adds
        if type(adds) is not tuple:
            continue
        for a in adds:
            if type(a) is not tuple or not a or a[0] in ("FORALL", ":PROTECTION"):
                continue
            for v in term_variables(a):
                if v not in known and not v.startswith("?_"):
                    checks.report(src.error(
                        f"operator {op.name}: variable {v} in the add list is bound neither by the head nor by "
                        f"the precondition", _find_node(item, v) or item, default=src.where(item),
                        cls=ShopDomainError))


def _arity_differs(given: int, more: bool, op: Operator) -> bool:
    """Whether a task of GIVEN arguments (MORE: and a rest of any length) can never fit OP's head.

    A rest variable on either side stands for any number of arguments; a
    dotted head SHOP2 cannot unify is simply not applicable there.
    """
    if op.rest:
        return given < op.arity and not more
    return given > op.arity if more else given != op.arity


def _find_node(tree: Any, sym: str) -> Any:
    """The innermost list of TREE that holds SYM directly (for its position)."""
    if type(tree) is Dotted:  # a dotted task or head: where its fixed part holds SYM
        return tree if sym in tree.items else None
    if type(tree) is not tuple:
        return None
    for e in tree:
        if type(e) is tuple or type(e) is Dotted:
            r = _find_node(e, sym)
            if r is not None:
                return r
    if sym in tree:
        return tree
    return None
