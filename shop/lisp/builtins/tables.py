"""Hash tables and arrays."""

from __future__ import annotations

from typing import Any

from ..errors import LispRuntimeError
from ..fuel import ENTRY_BYTES, SLOT_BYTES
from ..runtime import Runtime
from ..values import NIL, Character, Cons, HashTable, LispArray, T
from .common import index_arg, items_of, keywords, truthy, type_error
from .equality import make_table
from .registry import builtin

__all__ = ["gethash", "gethash_mv", "puthash", "aref", "aref1", "aref2", "aset", "aset1", "aset2"]

_TESTS = {"EQ": "EQ", "EQL": "EQL", "EQUAL": "EQUAL", "EQUALP": "EQUALP"}


def _test_name(test: Any) -> str:
    name = getattr(test, "lisp_name", test)
    if isinstance(name, str) and name in _TESTS:
        return name
    raise LispRuntimeError(f"make-hash-table: expected a :test of EQ, EQL, EQUAL or EQUALP, found {name}")


@builtin("MAKE-HASH-TABLE", rt=True)
def make_hash_table(rt: Runtime, *kw: Any) -> HashTable:
    opts = keywords(kw, (":TEST", ":SIZE", ":REHASH-SIZE", ":REHASH-THRESHOLD", ":WEAKNESS",
                         ":SYNCHRONIZED"), "make-hash-table")
    size = opts.get(":SIZE", 0)
    if type(size) is int and size > 0:
        rt.fuel.charge(min(size, 1 << 40) * 16, "make-hash-table :size")
    return make_table(_test_name(opts.get(":TEST", "EQL")))


def _table(h: Any, who: str) -> HashTable:
    if type(h) is HashTable:
        return h
    raise type_error(who, "a hash table", h)


def gethash_mv(key: Any, h: Any, default: Any = NIL) -> tuple[Any, Any]:
    value, found = _table(h, "gethash").get(key, default)
    return value, T if found else NIL


def gethash(key: Any, h: Any, default: Any = NIL) -> Any:
    if type(h) is HashTable:
        i = h.index.get(h.keyfn(key))
        if i is None:
            return default
        return h.slots[i][1]  # type: ignore[index]
    raise type_error("gethash", "a hash table", h)


builtin("GETHASH", mv=gethash_mv)(gethash)


@builtin("(SETF GETHASH)", rt=True)
def puthash(rt: Runtime, key: Any, h: Any, *rest: Any) -> Any:
    """``(setf (gethash key h [default]) value)``: REST is [default] value."""
    table = _table(h, "(setf gethash)")
    value = rest[-1]
    n = len(table.index)
    table.put(key, value)
    if len(table.index) != n:
        rt.fuel.bytes += ENTRY_BYTES
    return value


@builtin("REMHASH")
def remhash(key: Any, h: Any) -> Any:
    return T if _table(h, "remhash").remove(key) else NIL


@builtin("CLRHASH")
def clrhash(h: Any) -> Any:
    _table(h, "clrhash").clear()
    return h


@builtin("MAPHASH", rt=True)
def maphash(rt: Runtime, fn: Any, h: Any) -> Any:
    f = rt.function(fn, "maphash")
    for k, v in _table(h, "maphash").items():
        f(k, v)
    return NIL


@builtin("HASH-TABLE-COUNT")
def hash_table_count(h: Any) -> int:
    return len(_table(h, "hash-table-count"))


@builtin("HASH-TABLE-SIZE")
def hash_table_size(h: Any) -> int:
    return max(14, len(_table(h, "hash-table-size").slots))


@builtin("HASH-TABLE-TEST")
def hash_table_test(h: Any) -> str:
    return _table(h, "hash-table-test").test


builtin("HASH-TABLE-P")(lambda x: T if type(x) is HashTable else NIL)


# -- arrays --------------------------------------------------------------------------------

def _dims(spec: Any) -> tuple[int, ...]:
    if type(spec) is int:
        return (index_arg(spec, "make-array"),)
    return tuple(index_arg(d, "make-array") for d in items_of(spec, "make-array"))


def _default_element(element_type: Any) -> Any:
    name = element_type.car if type(element_type) is Cons else element_type
    if name in ("FIXNUM", "INTEGER", "BIT", "UNSIGNED-BYTE", "SIGNED-BYTE"):
        return 0
    if name in ("SINGLE-FLOAT", "FLOAT", "SHORT-FLOAT"):
        from ...terms import SingleFloat

        return SingleFloat(0.0)
    if name in ("DOUBLE-FLOAT", "LONG-FLOAT"):
        return 0.0
    if name in ("CHARACTER", "BASE-CHAR"):
        return Character("\x00")
    return NIL


def _contents(value: Any, dims: tuple[int, ...], out: list[Any]) -> None:
    if not dims:
        out.append(value)
        return
    items = items_of(value, "make-array :initial-contents")
    if len(items) != dims[0]:
        raise LispRuntimeError(f"make-array: :initial-contents has {len(items)} elements where the dimension "
                               f"is {dims[0]}")
    for e in items:
        _contents(e, dims[1:], out)


@builtin("MAKE-ARRAY", rt=True)
def make_array(rt: Runtime, spec: Any, *kw: Any) -> LispArray:
    opts = keywords(kw, (":INITIAL-ELEMENT", ":INITIAL-CONTENTS", ":ELEMENT-TYPE", ":ADJUSTABLE", ":FILL-POINTER",
                         ":DISPLACED-TO"), "make-array")
    if ":DISPLACED-TO" in opts:
        raise LispRuntimeError("make-array: displaced arrays are not supported")
    dims = _dims(spec)
    size = 1
    for d in dims:
        size *= d
    rt.fuel.charge(size * SLOT_BYTES, f"make-array of {size} elements")
    element_type = opts.get(":ELEMENT-TYPE", T)
    if ":INITIAL-CONTENTS" in opts:
        data: list[Any] = []
        _contents(opts[":INITIAL-CONTENTS"], dims, data)
    else:
        data = [opts.get(":INITIAL-ELEMENT", _default_element(element_type))] * size
    fill = opts.get(":FILL-POINTER", NIL)
    fp: int | None = None
    if truthy(fill):
        if len(dims) != 1:
            raise LispRuntimeError("make-array: only a vector can have a fill pointer")
        fp = dims[0] if fill == "T" else index_arg(fill, "make-array :fill-pointer")
    name = element_type.car if type(element_type) is Cons else element_type
    return LispArray(data, dims, fp, truthy(opts.get(":ADJUSTABLE", NIL)),
                     "CHARACTER" if name in ("CHARACTER", "BASE-CHAR") else T)


@builtin("VECTOR", rt=True)
def vector(rt: Runtime, *items: Any) -> LispArray:
    rt.fuel.charge(len(items) * SLOT_BYTES, "vector")
    return LispArray(list(items), (len(items),))


def _array(a: Any, who: str) -> LispArray:
    if type(a) is LispArray:
        return a
    raise type_error(who, "an array", a)


def _row_major(a: LispArray, idx: tuple[Any, ...], who: str) -> int:
    dims = a.dims
    if len(idx) != len(dims):
        raise LispRuntimeError(f"{who}: {len(idx)} subscripts for an array of rank {len(dims)}")
    flat = 0
    for i, d in zip(idx, dims):
        if type(i) is not int or not 0 <= i < d:
            raise LispRuntimeError(f"{who}: subscript {i} is out of bounds for an array of dimensions "
                                   f"{' '.join(map(str, dims))}")
        flat = flat * d + i
    return flat


def aref(a: Any, *idx: Any) -> Any:
    if type(a) is not LispArray:
        if type(a).__name__ == "LispString" and len(idx) == 1:
            from .strings import char

            return char(a, idx[0])
        raise type_error("aref", "an array", a)
    return a.data[_row_major(a, idx, "aref")]


def aref1(a: Any, i: Any) -> Any:
    if type(a) is LispArray and len(a.dims) == 1 and type(i) is int and 0 <= i < a.dims[0]:
        return a.data[i]
    return aref(a, i)


def aref2(a: Any, i: Any, j: Any) -> Any:
    if type(a) is LispArray:
        dims = a.dims
        if len(dims) == 2 and type(i) is int and type(j) is int:
            d1 = dims[1]
            if 0 <= i < dims[0] and 0 <= j < d1:
                return a.data[i * d1 + j]
    return aref(a, i, j)


def aset(a: Any, *rest: Any) -> Any:
    """``(setf (aref a i...) v)``: REST is the subscripts then the value."""
    arr = _array(a, "(setf aref)")
    value = rest[-1]
    arr.data[_row_major(arr, rest[:-1], "(setf aref)")] = value
    return value


def aset1(a: Any, i: Any, v: Any) -> Any:
    if type(a) is LispArray and len(a.dims) == 1 and type(i) is int and 0 <= i < a.dims[0]:
        a.data[i] = v
        return v
    return aset(a, i, v)


def aset2(a: Any, i: Any, j: Any, v: Any) -> Any:
    if type(a) is LispArray:
        dims = a.dims
        if len(dims) == 2 and type(i) is int and type(j) is int:
            d1 = dims[1]
            if 0 <= i < dims[0] and 0 <= j < d1:
                a.data[i * d1 + j] = v
                return v
    return aset(a, i, j, v)


builtin("AREF")(aref)
builtin("(SETF AREF)")(aset)
builtin("SVREF")(aref1)
builtin("(SETF SVREF)")(aset1)
builtin("ROW-MAJOR-AREF")(lambda a, i: _array(a, "row-major-aref").data[index_arg(i, "row-major-aref")])


@builtin("ARRAY-DIMENSIONS", rt=True)
def array_dimensions(rt: Runtime, a: Any) -> Any:
    from ..values import lisp_list

    dims = _array(a, "array-dimensions").dims
    rt.charge_cells(len(dims))
    return lisp_list(list(dims))


@builtin("ARRAY-DIMENSION")
def array_dimension(a: Any, axis: Any) -> int:
    dims = _array(a, "array-dimension").dims
    if type(axis) is not int or not 0 <= axis < len(dims):
        raise LispRuntimeError(f"array-dimension: axis {axis} is out of range for an array of rank {len(dims)}")
    return dims[axis]


builtin("ARRAY-RANK")(lambda a: len(_array(a, "array-rank").dims))
builtin("ARRAY-TOTAL-SIZE")(lambda a: len(_array(a, "array-total-size").data))
builtin("ARRAYP")(lambda x: T if type(x) is LispArray or type(x).__name__ == "LispString" else NIL)
builtin("VECTORP")(lambda x: T if (type(x) is LispArray and len(x.dims) == 1)
                   or type(x).__name__ == "LispString" else NIL)
builtin("SIMPLE-VECTOR-P")(lambda x: T if type(x) is LispArray and len(x.dims) == 1 and x.fill is None
                           and not x.adjustable else NIL)


def _fill_vector(v: Any, who: str) -> LispArray:
    arr = _array(v, who)
    if arr.fill is None:
        raise LispRuntimeError(f"{who}: the vector has no fill pointer")
    return arr


@builtin("FILL-POINTER")
def fill_pointer(v: Any) -> int:
    fp = _fill_vector(v, "fill-pointer").fill
    assert fp is not None
    return fp


@builtin("(SETF FILL-POINTER)")
def set_fill_pointer(v: Any, n: Any) -> Any:
    arr = _fill_vector(v, "(setf fill-pointer)")
    if type(n) is not int or not 0 <= n <= len(arr.data):
        raise LispRuntimeError(f"(setf fill-pointer): {n} is out of range")
    arr.fill = n
    return n


@builtin("VECTOR-PUSH")
def vector_push(x: Any, v: Any) -> Any:
    arr = _fill_vector(v, "vector-push")
    fp = arr.fill
    assert fp is not None
    if fp >= len(arr.data):
        return NIL
    arr.data[fp] = x
    arr.fill = fp + 1
    return fp


@builtin("VECTOR-PUSH-EXTEND", rt=True)
def vector_push_extend(rt: Runtime, x: Any, v: Any, extension: Any = None) -> int:
    arr = _fill_vector(v, "vector-push-extend")
    fp = arr.fill
    assert fp is not None
    if fp >= len(arr.data):
        grow = max(1, len(arr.data), extension if type(extension) is int else 0)
        rt.fuel.charge(grow * SLOT_BYTES, "vector-push-extend")
        arr.data.extend([NIL] * grow)
        arr.dims = (len(arr.data),)
    arr.data[fp] = x
    arr.fill = fp + 1
    return fp


@builtin("VECTOR-POP")
def vector_pop(v: Any) -> Any:
    arr = _fill_vector(v, "vector-pop")
    fp = arr.fill
    assert fp is not None
    if fp == 0:
        raise LispRuntimeError("vector-pop: the vector is empty")
    arr.fill = fp - 1
    return arr.data[fp - 1]
