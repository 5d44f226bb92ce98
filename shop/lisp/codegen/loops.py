"""``loop``, ``do``/``do*``, and the forms only loops contain (``BreakIf``, ``Collect``).

Every loop polls the fuel through a local counter (cheaper than the
global one).  The first driver becomes Python's loop (``for`` over a range
or a table's items, ``while`` over a list); later drivers step inside the
body, guarded by a first-iteration flag.  Matrix rows a loop indexes with
an index it never changes are looked up once, before it.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterator
from typing import Any

from .. import ir
from ..errors import LispProgramError
from ..values import NIL
from .binding import let_close, let_open
from .blocks import catch_exits_close, catch_exits_open
from .core import Gen, PyFn, rule
from .inline import compare_expr
from .pyast import assign, attr, call, if_, item, name, not_, num, store, test_is, test_is_not, tuple_

__all__ = ["array_variables"]

Step = Callable[[], None]


@rule("assign", ir.Loop)
def assign_loop(g: Gen, node: ir.Loop, f: PyFn, target: str) -> None:
    info = node.block
    result = info.py if info is not None else f.tmp()
    guard = catch_exits_open(g, info, f)
    _loop(g, node, f, result)
    catch_exits_close(g, info, f, guard, result)
    if target != result:
        f.emit(assign(target, name(result)))


def _refers(nodes: list[Any], var: ir.Var) -> bool:
    stack = list(nodes)
    while stack:
        n = stack.pop()
        if isinstance(n, (ir.Ref, ir.Setq)) and n.var is var:
            return True
        stack.extend(ir.children(n))
    return False


def _loop(g: Gen, node: ir.Loop, f: PyFn, result: str) -> None:
    for var, init in node.inits:
        g.bind_var(var, g.val(init, f), f)
    for x in node.prologue:
        g.eff(x, f)
    returns = node.block is not None and node.block.breaks
    flag = f.tmp() if returns else None  # True when the loop ends normally (not by return)
    if flag is not None:
        f.emit(assign(flag, num(False)))
    if node.first is not None:
        f.emit(assign(node.first.py, num(True)))
    counter = f.loop_counter()
    saved_rows = g.rows
    g.rows = {**saved_rows, **_hoist_rows(g, node, f)}
    loop, assign_vars, step = _header(g, node, f)
    saved_exit = g.exit_flag
    g.exit_flag = flag
    try:
        with f.into(loop.body):
            f.loop_tick(counter)
            assign_vars()
            _later_drivers(g, node, f)
            for x in node.body:
                g.eff(x, f)
            if node.first is not None:
                f.emit(assign(node.first.py, num(False)))
            if step is not None:
                step()
    finally:
        g.exit_flag = saved_exit
        g.rows = saved_rows
    if flag is not None:
        with f.into(loop.orelse):
            f.emit(assign(flag, num(True)))
        normal = if_(name(flag))
        f.emit(normal)
        f.push(normal.body)
    for x in node.epilogue:
        g.eff(x, f)
    g.assign(node.result, f, result)
    if flag is not None:
        f.pop()


def _hoist_rows(g: Gen, node: ir.Loop, f: PyFn) -> dict[tuple[ir.Var, ir.Var], str]:
    """Hold in locals the matrix rows the loop body indexes with a row that the loop never changes.

    ``(aref m i j)`` in a loop over J reads row I of M on every
    iteration; when nothing in the loop binds or assigns I (nor M, which
    is never assigned), the row is looked up once, before the loop.
    """
    candidates = [n for n in _walk(list(node.body))
                  if isinstance(n, ir.Call) and n.builtin and n.name in ("AREF", "(SETF AREF)")
                  and len(n.args) == (3 if n.name == "AREF" else 4)]
    if not candidates:  # most loops index no matrix: skip the walk for what they change
        return {}
    changed: set[ir.Var] = set()
    stack: list[Any] = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, ir.Setq):
            changed.add(n.var)
        elif isinstance(n, (ir.Let, ir.Do)):
            changed.update(t for t, *_ in n.binds if isinstance(t, ir.Var))
        elif isinstance(n, ir.Loop):
            changed.update(v for v, _ in n.inits)
            for d, _ in n.drivers:
                changed.update(getattr(d, k) for k in ("var", "key", "value") if getattr(d, k, None) is not None)
        elif isinstance(n, ir.MVBind):
            changed.update(v for v in n.vars if isinstance(v, ir.Var))
        stack.extend(ir.children(n))
    found: dict[tuple[ir.Var, ir.Var], str] = {}
    for n in candidates:
        matrix, row = g.shadowed(n.args[0], f), n.args[1]
        if matrix is None or not isinstance(row, ir.Ref) or row.var in changed or row.var.boxed:
            continue
        key = (matrix, row.var)
        if key not in found and key not in g.rows:
            held = f.tmp()
            f.emit(assign(held, call("_arow", name(matrix.py), name(matrix.py + "b"), g.var_ref(row.var))))
            found[key] = held
    return found


def _walk(nodes: list[Any]) -> Iterator[Any]:
    stack = list(nodes)
    while stack:
        n = stack.pop()
        yield n
        if not isinstance(n, (ir.Loop, ir.Do, ir.Lambda)):
            stack.extend(ir.children(n))


def _header(g: Gen, node: ir.Loop, f: PyFn) -> tuple[ast.While | ast.For, Step, Step | None]:
    """Emit the Python loop of the first driver.

    Returns it, what assigns the driver's variable at the top of each
    iteration, and what steps it at the end (None when Python's loop steps it).
    """
    if not node.drivers:
        loop: ast.While | ast.For = ast.While(test=num(True), body=[], orelse=[])
        f.emit(loop)
        return loop, (lambda: None), None
    d, post = node.drivers[0]

    def with_post(assign_vars: Step | None) -> Step:
        def run() -> None:
            if assign_vars is not None:
                assign_vars()
            for x in post:
                g.eff(x, f)

        return run

    def for_(target: ast.expr, source: ast.expr) -> ast.For:
        return ast.For(target=target, iter=source, body=[], orelse=[], type_comment=None)

    if isinstance(d, ir.RangeDriver):
        if d.end is not None and not d.var.boxed and not _refers(node.epilogue + [node.result], d.var) \
                and not _assigns_in_body(node, d.var):
            start = g.val(d.start, f)
            end = g.val(d.end, f)
            step = g.val(d.step, f)
            ops = {"<": 0, "<=": 1, ">": 2, ">=": 3}
            loop = for_(store(d.var.py), call("_range", start, end, step, num(ops[d.test])))
            f.emit(loop)
            return loop, with_post(None), None
        # a while loop: the test at the top, the step at the end of the body
        ref = g.var_ref(d.var)
        if d.end is not None:
            end = g.stable(g.val(d.end, f), f)
            loop = ast.While(test=compare_expr(d.test, ref, end), body=[], orelse=[])
        else:
            loop = ast.While(test=num(True), body=[], orelse=[])
        step_expr = g.stable(g.val(d.step, f), f) if d.end is None else g.val(d.step, f)
        f.emit(loop)
        return loop, with_post(None), lambda: g.set_var(d.var, call("_add2", g.var_ref(d.var), step_expr), f)
    if isinstance(d, ir.ListDriver):
        cursor = d.cursor.py
        by = g.stable(g.val(d.by, f), f) if d.by is not None else None
        f.emit(assign(cursor, g.val(d.items, f)))
        loop = ast.While(test=test_is(call("_type", name(cursor)), name("Cons")), body=[], orelse=[])
        f.emit(loop)

        def assign_list() -> None:
            (g.bind_var if d.rebind else g.set_var)(d.var, name(cursor) if d.on else attr(name(cursor), "car"), f)
            nxt = attr(name(cursor), "cdr") if by is None else call(call("_fn", by), name(cursor))
            f.emit(assign(cursor, nxt))

        return loop, with_post(assign_list), None
    if isinstance(d, ir.VectorDriver):
        held = f.tmp()
        loop = for_(store(held), call("_vitems", g.val(d.vector, f)))
        f.emit(loop)
        return loop, with_post(lambda: g.set_var(d.var, name(held), f)), None
    if isinstance(d, ir.HashDriver):
        k, v = f.tmp(), f.tmp()
        loop = for_(tuple_([store(k), store(v)], ast.Store()), call("_hitems", g.val(d.table, f)))
        f.emit(loop)

        def assign_kv() -> None:
            if d.key is not None:
                g.set_var(d.key, name(k), f)
            if d.value is not None:
                g.set_var(d.value, name(v), f)

        return loop, with_post(assign_kv), None
    if isinstance(d, ir.RepeatDriver):
        loop = for_(store("_"), call("_repeat", g.val(d.count, f)))
        f.emit(loop)
        return loop, with_post(None), None
    if isinstance(d, ir.EqualsDriver):
        g.set_var(d.var, g.val(d.init, f), f)
        loop = ast.While(test=num(True), body=[], orelse=[])
        f.emit(loop)
        then = d.then if d.then is not None else d.init
        return loop, with_post(None), lambda: g.set_var(d.var, g.val(then, f), f)
    raise LispProgramError(f"unknown loop driver {d!r}")


def _assigns_in_body(node: ir.Loop, var: ir.Var) -> bool:
    for n in _walk(list(node.body) + [p for _, post in node.drivers for p in post]):
        if isinstance(n, ir.Setq) and n.var is var:
            return True
    return False


def _exit(g: Gen, f: PyFn) -> None:
    """Leave the loop normally (its epilogue runs)."""
    if g.exit_flag is not None:
        f.emit(assign(g.exit_flag, num(True)))
    f.emit(ast.Break())


def _exit_if(g: Gen, f: PyFn, cond: ast.expr) -> None:
    arm = if_(cond)
    f.emit(arm)
    with f.into(arm.body):
        _exit(g, f)


def _later_drivers(g: Gen, node: ir.Loop, f: PyFn) -> None:
    first = node.first.py if node.first is not None else None
    for d, post in node.drivers[1:]:
        assert first is not None
        if isinstance(d, ir.RangeDriver):
            step = g.val(d.step, f)
            arm = if_(not_(name(first)))
            f.emit(arm)
            with f.into(arm.body):
                g.set_var(d.var, call("_add2", g.var_ref(d.var), step), f)
            if d.end is not None:
                end = g.val(d.end, f)
                _exit_if(g, f, not_(compare_expr(d.test, g.var_ref(d.var), end)))
        elif isinstance(d, ir.ListDriver):
            cursor = d.cursor.py
            arm = if_(name(first))
            f.emit(arm)
            with f.into(arm.body):
                f.emit(assign(cursor, g.val(d.items, f)))
            with f.into(arm.orelse):
                if d.by is None:
                    f.emit(assign(cursor, attr(name(cursor), "cdr")))
                else:
                    f.emit(assign(cursor, call(call("_fn", g.val(d.by, f)), name(cursor))))
            _exit_if(g, f, test_is_not(call("_type", name(cursor)), name("Cons")))
            g.set_var(d.var, name(cursor) if d.on else attr(name(cursor), "car"), f)
        elif isinstance(d, (ir.VectorDriver, ir.HashDriver, ir.RepeatDriver)):
            cursor = d.cursor.py
            if isinstance(d, ir.VectorDriver):
                source = call("_vitems", g.val(d.vector, f))
            elif isinstance(d, ir.HashDriver):
                source = call("_hitems", g.val(d.table, f))
            else:
                source = call("_repeat", g.val(d.count, f))
            f.emit(if_(name(first), [g.locate(assign(cursor, call("_iter", source)), f.pos)]))
            held = f.tmp()
            f.emit(assign(held, call("_next", name(cursor), name("_U"))))
            _exit_if(g, f, test_is(name(held), name("_U")))
            if isinstance(d, ir.VectorDriver):
                g.set_var(d.var, name(held), f)
            elif isinstance(d, ir.HashDriver):
                if d.key is not None:
                    g.set_var(d.key, item(name(held), num(0)), f)
                if d.value is not None:
                    g.set_var(d.value, item(name(held), num(1)), f)
        elif isinstance(d, ir.EqualsDriver):
            then = d.then if d.then is not None else d.init
            arm = if_(name(first))
            f.emit(arm)
            with f.into(arm.body):
                g.set_var(d.var, g.val(d.init, f), f)
            with f.into(arm.orelse):
                g.set_var(d.var, g.val(then, f), f)
        for x in post:
            g.eff(x, f)


@rule("eff", ir.BreakIf)
def eff_break_if(g: Gen, node: ir.BreakIf, f: PyFn) -> None:
    cond = g.test(node.test, f)
    _exit_if(g, f, not_(cond) if node.negate else cond)


@rule("eff", ir.Collect)
def eff_collect(g: Gen, node: ir.Collect, f: PyFn) -> None:
    value = g.val(node.value, f)
    tail = g.var_ref(node.tail)
    first: ast.expr
    last: ast.expr
    pair = None
    if node.kind == "collect":
        cell = f.tmp()
        f.emit(assign(cell, call("_kons", value, name("NIL"))))
        first, last = name(cell), name(cell)
    else:
        pair = f.tmp()
        f.emit(assign(pair, call("_chain", value, num(node.kind == "append"))))
        some = if_(test_is_not(name(pair), num(None)))
        f.emit(some)
        f.push(some.body)
        first, last = item(name(pair), num(0)), item(name(pair), num(1))
    arm = if_(test_is(tail, name("NIL")))
    f.emit(arm)
    with f.into(arm.body):
        g.set_var(node.head, first, f)
    with f.into(arm.orelse):
        f.emit(assign(attr(g.var_ref(node.tail), "cdr", ast.Store()), first))
    g.set_var(node.tail, last, f)
    if pair is not None:
        f.pop()


@rule("assign", ir.Do)
def assign_do(g: Gen, node: ir.Do, f: PyFn, target: str) -> None:
    info = node.block
    result = info.py
    let = ir.Let([(t, init) for t, init, _ in node.binds], ir.Const(NIL), node.sequential)
    specials = let_open(g, let, f)
    guard = catch_exits_open(g, info, f)
    end = f.capture(lambda: g.test(node.end, f))
    pure = not end.stmts  # the end test is one expression: it can be the while's own test
    flag = None
    counter = f.loop_counter()
    if pure:
        loop = ast.While(test=not_(end.expr), body=[], orelse=[])
    else:
        flag = f.tmp()
        f.emit(assign(flag, num(False)))
        loop = ast.While(test=num(True), body=[], orelse=[])
    f.emit(loop)
    with f.into(loop.body):
        f.loop_tick(counter)
        if flag is not None:
            stop = if_(g.test(node.end, f))
            f.emit(stop)
            with f.into(stop.body):
                f.emit(assign(flag, num(True)))
                f.emit(ast.Break())
        g.eff(node.body, f)
        steps = [(t, s) for t, _, s in node.binds if s is not None]
        if node.sequential or len(steps) <= 1:
            for t, s in steps:
                _set_target(g, t, g.val(s, f), f)
        else:
            temps = []
            for t, s in steps:
                held = f.tmp()
                f.emit(assign(held, g.val(s, f)))
                temps.append((t, held))
            for t, held in temps:
                _set_target(g, t, name(held), f)
    if flag is None:
        with f.into(loop.orelse):
            g.assign(node.result, f, result)
    else:
        done = if_(name(flag))
        f.emit(done)
        with f.into(done.body):
            g.assign(node.result, f, result)
    catch_exits_close(g, info, f, guard, result)
    let_close(g, specials, f)
    if target != result:
        f.emit(assign(target, name(result)))


def _set_target(g: Gen, t: ir.Var | str, e: ast.expr, f: PyFn) -> None:
    if isinstance(t, ir.Var):
        g.set_var(t, e, f)
    else:
        g.set_global(t, e, f)


# -- which variables hold arrays worth keeping in locals ----------------------------------------------

_ARRAY_OPS = ("AREF", "SVREF", "(SETF AREF)", "(SETF SVREF)")


def array_variables(root: ir.Node) -> set[ir.Var]:
    """Variables never assigned that their own function indexes with aref/svref."""
    out: set[ir.Var] = set()
    stack: list[tuple[Any, ir.FnInfo | None]] = [(root, None)]
    while stack:
        node, fn = stack.pop()
        if isinstance(node, ir.Lambda):
            fn = node.fn
        elif isinstance(node, ir.Call) and node.name in _ARRAY_OPS and node.builtin and node.args:
            first = node.args[0]
            if isinstance(first, ir.Ref) and not first.var.assigned and (fn is None or first.var.fn is fn):
                out.add(first.var)
        stack.extend((c, fn) for c in ir.children(node))
    return out


