"""Sequence functions over lists, vectors and strings.

Each works on the elements as a Python list and rebuilds a sequence of the
argument's kind.  ``sort`` on a list is stable, as SBCL's merge sort is, and
reuses the list's conses (the sorted elements are written back into them),
so it allocates nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ...terms import LispString
from ..errors import LispRuntimeError
from ..fuel import POLL_MASK, WALK_MASK, poll, spend
from ..runtime import Runtime
from ..values import NIL, Character, Cons, LispArray, T
from .common import index_arg, items_of, key_of, keywords, rebuild, seq_kind, test_of, truthy, type_error
from .equality import eql
from .registry import builtin

__all__ = ["length", "elt", "sort_items"]

_SEQ_KEYS = (":TEST", ":TEST-NOT", ":KEY", ":START", ":END", ":COUNT", ":FROM-END")


def _bounds(opts: dict[str, Any], n: int, who: str) -> tuple[int, int]:
    start = opts.get(":START", 0)
    end = opts.get(":END", NIL)
    index_arg(start, who)
    if end == () and type(end) is tuple:
        end = n
    index_arg(end, who)
    if not start <= end <= n:
        raise LispRuntimeError(f"{who}: the bounds :start {start} :end {end} do not fit a sequence of length {n}")
    return start, end


@builtin("LENGTH")
def length(x: Any) -> int:
    t = type(x)
    if t is Cons:
        n = 0
        _n = 0
        while type(x) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            n += 1
            x = x.cdr
        if not (x == () and type(x) is tuple):
            raise type_error("length", "a proper list", x)
        return n
    if t is tuple and x == ():
        return 0
    if t is LispString:
        return len(x)
    if t is LispArray and len(x.dims) == 1:
        return x.fill if x.fill is not None else len(x.data)
    raise type_error("length", "a sequence", x)


@builtin("ELT")
def elt(x: Any, i: Any) -> Any:
    index_arg(i, "elt")
    t = type(x)
    if t is Cons:
        p = x
        for _ in range(i):
            if type(p) is not Cons:
                break
            p = p.cdr
        if type(p) is Cons:
            return p.car
    elif t is LispString:
        if i < len(x):
            return Character(x[i])
    elif t is LispArray and len(x.dims) == 1:
        if i < length(x):
            return x.data[i]
    elif not (t is tuple and x == ()):
        raise type_error("elt", "a sequence", x)
    raise LispRuntimeError(f"elt: index {i} is out of bounds for a sequence of length {length(x)}")


@builtin("(SETF ELT)")
def set_elt(x: Any, i: Any, v: Any) -> Any:
    index_arg(i, "(setf elt)")
    if type(x) is Cons:
        p = x
        for _ in range(i):
            p = p.cdr if type(p) is Cons else p
        if type(p) is Cons:
            p.car = v
            return v
    elif type(x) is LispArray and len(x.dims) == 1 and i < length(x):
        x.data[i] = v
        return v
    elif type(x) is LispString:
        raise LispRuntimeError("(setf elt): strings are immutable in this interpreter")
    raise LispRuntimeError(f"(setf elt): index {i} is out of bounds")


@builtin("SUBSEQ", rt=True)
def subseq(rt: Runtime, x: Any, start: Any, end: Any = NIL) -> Any:
    kind = seq_kind(x, "subseq")
    if kind == "string":
        s, e = _bounds({":START": start, ":END": end}, len(x), "subseq")
        rt.fuel.charge(e - s, "subseq")
        return LispString(x[s:e])
    items = items_of(x, "subseq")
    s, e = _bounds({":START": start, ":END": end}, len(items), "subseq")
    return rebuild(rt, kind, items[s:e], "subseq")


@builtin("COPY-SEQ", rt=True)
def copy_seq(rt: Runtime, x: Any) -> Any:
    kind = seq_kind(x, "copy-seq")
    if kind == "string":
        rt.fuel.charge(len(x), "copy-seq")
        return LispString(str(x))
    return rebuild(rt, kind, list(items_of(x, "copy-seq")), "copy-seq")


@builtin("REVERSE", rt=True)
def reverse(rt: Runtime, x: Any) -> Any:
    kind = seq_kind(x, "reverse")
    if kind == "string":
        rt.fuel.charge(len(x), "reverse")
        return LispString(x[::-1])
    if kind == "list":
        out: Any = NIL
        n = 0
        p = x
        _n = 0
        while type(p) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            out = Cons(p.car, out)
            p = p.cdr
            n += 1
        rt.charge_cells(n)
        return out
    return rebuild(rt, kind, list(reversed(items_of(x, "reverse"))), "reverse")


@builtin("NREVERSE", rt=True)
def nreverse(rt: Runtime, x: Any) -> Any:
    if type(x) is Cons:
        prev: Any = NIL
        _n = 0
        while type(x) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            nxt = x.cdr
            x.cdr = prev
            prev, x = x, nxt
        return prev
    if type(x) is LispArray and len(x.dims) == 1:
        n = length(x)
        x.data[:n] = x.data[:n][::-1]
        return x
    return reverse(rt, x)


def _matcher(rt: Runtime, opts: dict[str, Any], who: str, item: Any = None,
             pred: Any = None, negate: bool = False) -> Callable[[Any], bool]:
    """A one-argument test for an element: item-and-:test or a predicate."""
    key = key_of(rt, opts, who)
    if pred is not None:
        f = rt.function(pred, who)
        if key is None:
            return lambda e: truthy(f(e)) != negate
        return lambda e: truthy(f(key(e))) != negate
    test = test_of(rt, opts, who)
    if key is None:
        return lambda e: test(item, e)
    return lambda e: test(item, key(e))


def _remove(rt: Runtime, x: Any, match: Callable[[Any], bool], opts: dict[str, Any], who: str) -> Any:
    kind = seq_kind(x, who)
    items = items_of(x, who)
    start, end = _bounds(opts, len(items), who)
    count = opts.get(":COUNT", NIL)
    limit = len(items) if count == () and type(count) is tuple else max(0, count)
    drop = [False] * len(items)
    indices = range(start, end)
    if truthy(opts.get(":FROM-END", NIL)):
        indices = range(end - 1, start - 1, -1)
    for i in indices:
        if limit <= 0:
            break
        if match(items[i]):
            drop[i] = True
            limit -= 1
    if not any(drop):
        return x
    return rebuild(rt, kind, [e for e, d in zip(items, drop) if not d], who)


def _register_remove(name: str) -> None:
    who = name.lower()

    def remove(rt: Runtime, item: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, _SEQ_KEYS, who)
        return _remove(rt, x, _matcher(rt, opts, who, item=item), opts, who)

    def remove_if(rt: Runtime, pred: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, _SEQ_KEYS, who + "-if")
        return _remove(rt, x, _matcher(rt, opts, who + "-if", pred=pred), opts, who + "-if")

    def remove_if_not(rt: Runtime, pred: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, _SEQ_KEYS, who + "-if-not")
        return _remove(rt, x, _matcher(rt, opts, who + "-if-not", pred=pred, negate=True), opts, who + "-if-not")

    builtin(name, rt=True)(remove)
    builtin(name + "-IF", rt=True)(remove_if)
    builtin(name + "-IF-NOT", rt=True)(remove_if_not)


_register_remove("REMOVE")
_register_remove("DELETE")


def _dedupe(rt: Runtime, x: Any, *kw: Any, who: str) -> Any:
    opts = keywords(kw, _SEQ_KEYS, who)
    test = test_of(rt, opts, who)
    key = key_of(rt, opts, who)
    kind = seq_kind(x, who)
    items = items_of(x, who)
    keys = items if key is None else [key(e) for e in items]
    start, end = _bounds(opts, len(items), who)
    keep = []
    from_end = truthy(opts.get(":FROM-END", NIL))
    for i, e in enumerate(items):
        if start <= i < end:
            spend(i - start if from_end else end - i)
            if from_end:
                dup = any(test(keys[j], keys[i]) for j in range(start, i))
            else:
                dup = any(test(keys[i], keys[j]) for j in range(i + 1, end))
            if dup:
                continue
        keep.append(e)
    if len(keep) == len(items):
        return x
    return rebuild(rt, kind, keep, who)


builtin("REMOVE-DUPLICATES", rt=True)(lambda rt, x, *kw: _dedupe(rt, x, *kw, who="remove-duplicates"))
builtin("DELETE-DUPLICATES", rt=True)(lambda rt, x, *kw: _dedupe(rt, x, *kw, who="delete-duplicates"))


def _search_index(rt: Runtime, x: Any, match: Callable[[Any], bool], opts: dict[str, Any],
                  who: str) -> tuple[int | None, list[Any]]:
    items = items_of(x, who)
    start, end = _bounds(opts, len(items), who)
    indices = range(end - 1, start - 1, -1) if truthy(opts.get(":FROM-END", NIL)) else range(start, end)
    for i in indices:
        if match(items[i]):
            return i, items
    return None, items


def _register_search(name: str, result: Callable[[int | None, list[Any]], Any]) -> None:
    who = name.lower()
    keys = (":TEST", ":TEST-NOT", ":KEY", ":START", ":END", ":FROM-END")

    def by_item(rt: Runtime, item: Any, x: Any, *kw: Any) -> Any:
        if not kw and type(x) is Cons and name == "FIND":
            p = x
            _n = 0
            while type(p) is Cons:
                _n += 1
                if not _n & POLL_MASK:
                    poll()
                if eql(item, p.car):
                    return p.car
                p = p.cdr
            return NIL
        opts = keywords(kw, keys, who)
        return result(*_search_index(rt, x, _matcher(rt, opts, who, item=item), opts, who))

    def by_pred(rt: Runtime, pred: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, keys, who + "-if")
        return result(*_search_index(rt, x, _matcher(rt, opts, who + "-if", pred=pred), opts, who + "-if"))

    def by_not(rt: Runtime, pred: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, keys, who + "-if-not")
        return result(*_search_index(rt, x, _matcher(rt, opts, who + "-if-not", pred=pred, negate=True), opts,
                                     who + "-if-not"))

    builtin(name, rt=True)(by_item)
    builtin(name + "-IF", rt=True)(by_pred)
    builtin(name + "-IF-NOT", rt=True)(by_not)


_register_search("FIND", lambda i, items: NIL if i is None else items[i])
_register_search("POSITION", lambda i, items: NIL if i is None else i)


def _register_count() -> None:
    keys = (":TEST", ":TEST-NOT", ":KEY", ":START", ":END", ":FROM-END")

    def count_in(rt: Runtime, x: Any, match: Callable[[Any], bool], opts: dict[str, Any], who: str) -> int:
        items = items_of(x, who)
        start, end = _bounds(opts, len(items), who)
        return sum(1 for e in items[start:end] if match(e))

    def count(rt: Runtime, item: Any, x: Any, *kw: Any) -> int:
        opts = keywords(kw, keys, "count")
        return count_in(rt, x, _matcher(rt, opts, "count", item=item), opts, "count")

    def count_if(rt: Runtime, pred: Any, x: Any, *kw: Any) -> int:
        opts = keywords(kw, keys, "count-if")
        return count_in(rt, x, _matcher(rt, opts, "count-if", pred=pred), opts, "count-if")

    def count_if_not(rt: Runtime, pred: Any, x: Any, *kw: Any) -> int:
        opts = keywords(kw, keys, "count-if-not")
        return count_in(rt, x, _matcher(rt, opts, "count-if-not", pred=pred, negate=True), opts, "count-if-not")

    builtin("COUNT", rt=True)(count)
    builtin("COUNT-IF", rt=True)(count_if)
    builtin("COUNT-IF-NOT", rt=True)(count_if_not)


_register_count()


def _register_quantifier(name: str, on_true: Any, on_end: Any, negate: bool, value: bool) -> None:
    who = name.lower()

    def apply(rt: Runtime, pred: Any, *seqs: Any) -> Any:
        if not seqs:
            raise LispRuntimeError(f"{who}: expected at least one sequence")
        f = rt.function(pred, who)
        for args in zip(*[items_of(s, who) for s in seqs]):
            r = f(*args)
            if truthy(r) != negate:
                return r if value else on_true
        return on_end

    builtin(name, rt=True)(apply)


_register_quantifier("SOME", None, NIL, False, True)
_register_quantifier("EVERY", NIL, T, True, False)
_register_quantifier("NOTANY", NIL, T, False, False)
_register_quantifier("NOTEVERY", T, NIL, True, False)


@builtin("REDUCE", rt=True)
def reduce(rt: Runtime, fn: Any, x: Any, *kw: Any) -> Any:
    opts = keywords(kw, (":KEY", ":FROM-END", ":START", ":END", ":INITIAL-VALUE"), "reduce")
    f = rt.function(fn, "reduce")
    key = key_of(rt, opts, "reduce")
    items = items_of(x, "reduce")
    start, end = _bounds(opts, len(items), "reduce")
    items = items[start:end]
    if key is not None:
        items = [key(e) for e in items]
    from_end = truthy(opts.get(":FROM-END", NIL))
    if ":INITIAL-VALUE" in opts:
        items = items + [opts[":INITIAL-VALUE"]] if from_end else [opts[":INITIAL-VALUE"]] + items
    if not items:
        return f()
    if from_end:
        acc = items[-1]
        for e in reversed(items[:-1]):
            acc = f(e, acc)
        return acc
    acc = items[0]
    for e in items[1:]:
        acc = f(acc, e)
    return acc


_compared = 0  # comparisons made by sort, in every thread


def sort_items(items: list[Any], pred: Callable[[Any, Any], Any], key: Callable[[Any], Any] | None) -> list[Any]:
    """ITEMS stably sorted by the Lisp predicate PRED (one call per comparison)."""

    class Key:
        __slots__ = ("v",)

        def __init__(self, v: Any) -> None:
            self.v = v

        def __lt__(self, other: Key) -> bool:
            global _compared
            _compared += 1
            if not _compared & WALK_MASK:  # a builtin predicate counts no steps of its own
                poll()
            return truthy(pred(self.v, other.v))

    if key is None:
        return sorted(items, key=Key)
    keyed = [(Key(key(e)), i) for i, e in enumerate(items)]
    keyed.sort(key=lambda p: p[0])
    return [items[i] for _, i in keyed]


def _sort(rt: Runtime, x: Any, pred: Any, *kw: Any, who: str) -> Any:
    opts = keywords(kw, (":KEY",), who)
    f = rt.function(pred, who)
    key = key_of(rt, opts, who)
    kind = seq_kind(x, who)
    items = sort_items(items_of(x, who), f, key)
    if kind == "list":
        p = x
        for e in items:
            p.car = e
            p = p.cdr
        return x
    if kind == "vector":
        x.data[: len(items)] = items
        return x
    return rebuild(rt, kind, items, who)


builtin("SORT", rt=True)(lambda rt, x, pred, *kw: _sort(rt, x, pred, *kw, who="sort"))
builtin("STABLE-SORT", rt=True)(lambda rt, x, pred, *kw: _sort(rt, x, pred, *kw, who="stable-sort"))


def _result_kind(spec: Any, who: str) -> str | None:
    name = spec.car if type(spec) is Cons else spec
    if name == () and type(name) is tuple:
        return None
    if name in ("LIST", "CONS"):
        return "list"
    if name in ("VECTOR", "SIMPLE-VECTOR", "ARRAY", "SIMPLE-ARRAY"):
        return "vector"
    if name in ("STRING", "SIMPLE-STRING", "BASE-STRING"):
        return "string"
    raise type_error(who, "a sequence type (list, vector or string)", spec)


@builtin("MAP", rt=True)
def lisp_map(rt: Runtime, spec: Any, fn: Any, *seqs: Any) -> Any:
    kind = _result_kind(spec, "map")
    f = rt.function(fn, "map")
    out = [f(*args) for args in zip(*[items_of(s, "map") for s in seqs])]
    return NIL if kind is None else rebuild(rt, kind, out, "map")


@builtin("CONCATENATE", rt=True)
def concatenate(rt: Runtime, spec: Any, *seqs: Any) -> Any:
    kind = _result_kind(spec, "concatenate")
    if kind == "string" and all(type(s) is LispString for s in seqs):
        rt.fuel.charge(sum(len(s) for s in seqs), "concatenate")
        return LispString("".join(seqs))
    items: list[Any] = []
    for s in seqs:
        items.extend(items_of(s, "concatenate"))
    return NIL if kind is None else rebuild(rt, kind, items, "concatenate")


@builtin("FILL")
def fill(x: Any, item: Any, *kw: Any) -> Any:
    opts = keywords(kw, (":START", ":END"), "fill")
    if type(x) is Cons:
        items = items_of(x, "fill")
        start, end = _bounds(opts, len(items), "fill")
        p = x
        for i in range(end):
            if i >= start:
                p.car = item
            p = p.cdr
        return x
    if type(x) is LispArray and len(x.dims) == 1:
        start, end = _bounds(opts, length(x), "fill")
        for i in range(start, end):
            x.data[i] = item
        return x
    raise type_error("fill", "a list or a vector", x)


def _substitute(rt: Runtime, new: Any, x: Any, kw: tuple[Any, ...], who: str, item: Any = None,
                pred: Any = None) -> Any:
    opts = keywords(kw, _SEQ_KEYS, who)
    match = _matcher(rt, opts, who, item=item, pred=pred)
    return rebuild(rt, seq_kind(x, who), [new if match(e) else e for e in items_of(x, who)], who)


builtin("SUBSTITUTE", rt=True)(lambda rt, new, old, x, *kw: _substitute(rt, new, x, kw, "substitute", item=old))
builtin("SUBSTITUTE-IF", rt=True)(lambda rt, new, pred, x, *kw: _substitute(rt, new, x, kw, "substitute-if",
                                                                          pred=pred))


@builtin("SEARCH", rt=True)
def search(rt: Runtime, needle: Any, hay: Any, *kw: Any) -> Any:
    opts = keywords(kw, (":TEST", ":KEY", ":FROM-END"), "search")
    test = test_of(rt, opts, "search")
    a, b = items_of(needle, "search"), items_of(hay, "search")
    starts = range(len(b) - len(a), -1, -1) if truthy(opts.get(":FROM-END", NIL)) else range(len(b) - len(a) + 1)
    for i in starts:
        spend(len(a) + 1)
        if all(test(a[j], b[i + j]) for j in range(len(a))):
            return i
    return NIL


@builtin("COERCE", rt=True)
def coerce(rt: Runtime, x: Any, spec: Any) -> Any:
    name = spec.car if type(spec) is Cons else spec
    if name in ("FLOAT", "SINGLE-FLOAT", "SHORT-FLOAT"):
        from .numbers import lisp_float

        return lisp_float(x)
    if name in ("DOUBLE-FLOAT", "LONG-FLOAT"):
        from .numbers import lisp_float

        return lisp_float(x, 1.0)
    if name == "T":
        return x
    if name == "CHARACTER":
        if type(x) is Character:
            return x
        if type(x) is LispString and len(x) == 1 or type(x) is str and len(x) == 1:
            return Character(x)
        raise type_error("coerce", "a designator of one character", x)
    if name == "FUNCTION":
        if type(x) is str:
            return rt.function(x, "coerce")
        if callable(x):
            return x
        from ..errors import LispSandboxError

        raise LispSandboxError("coerce: making a function of a list (a lambda expression as data) is refused: "
                               "the sandbox does not evaluate data")
    kind = _result_kind(spec, "coerce")
    if kind is None:
        return NIL
    if seq_kind(x, "coerce") == kind and kind != "list":
        return x
    if kind == "list" and seq_kind(x, "coerce") == "list":
        return x
    return rebuild(rt, kind, list(items_of(x, "coerce")), "coerce")
