"""Hash tables and arrays."""

from __future__ import annotations

from typing import Any

from ...terms import LispString
from ..errors import LispRuntimeError
from ..fuel import ENTRY_BYTES, SLOT_BYTES
from ..printer import brief_string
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
        t = type(key)
        entry = h.index.get(key if t is str or t is int else h.keyfn(key))
        return default if entry is None else entry[1]
    raise type_error("gethash", "a hash table", h)


builtin("GETHASH", mv=gethash_mv)(gethash)


@builtin("(SETF GETHASH)", rt=True)
def puthash(rt: Runtime, key: Any, h: Any, *rest: Any) -> Any:
    """``(setf (gethash key h [default]) value)``: REST is [default] value."""
    table = _table(h, "(setf gethash)")
    value = rest[-1]
    if table.put(key, value):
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
            raise LispRuntimeError(f"{who}: subscript {brief_string(i)} is out of bounds for an array of "
                                   f"dimensions {' '.join(map(str, dims))}", condition_type="TYPE-ERROR")
        flat = flat * d + i
    return flat


def aref(a: Any, *idx: Any) -> Any:
    if type(a) is not LispArray:
        if type(a) is LispString and len(idx) == 1:
            from .strings import char

            return char(a, idx[0])
        raise type_error("aref", "an array", a)
    return a.flat_get(_row_major(a, idx, "aref"))


def aref1(a: Any, i: Any) -> Any:
    if type(a) is LispArray and type(i) is int and i >= 0 and a.rows is None:
        try:
            return a.data[i]
        except IndexError:
            pass
    return aref(a, i)


def aref2(a: Any, i: Any, j: Any) -> Any:
    if type(a) is LispArray and type(i) is int and type(j) is int and (i | j) >= 0:
        try:
            return a.rows[i][j]  # type: ignore[index]
        except (IndexError, TypeError):
            pass
    return aref(a, i, j)


def aset(a: Any, *rest: Any) -> Any:
    """``(setf (aref a i...) v)``: REST is the subscripts then the value."""
    arr = _array(a, "(setf aref)")
    value = rest[-1]
    arr.flat_set(_row_major(arr, rest[:-1], "(setf aref)"), value)
    return value


def aset1(a: Any, i: Any, v: Any) -> Any:
    if type(a) is LispArray and type(i) is int and i >= 0 and a.rows is None:
        try:
            a.data[i] = v
            return v
        except IndexError:
            pass
    return aset(a, i, v)


def aset2(a: Any, i: Any, j: Any, v: Any) -> Any:
    if type(a) is LispArray and type(i) is int and type(j) is int and (i | j) >= 0:
        try:
            a.rows[i][j] = v  # type: ignore[index]
            return v
        except (IndexError, TypeError):
            pass
    return aset(a, i, j, v)


class _Row:
    """Stands for a row of something that is not a matrix: subscripts go the general way."""

    __slots__ = ("a", "i")

    def __init__(self, a: Any, i: Any) -> None:
        self.a = a
        self.i = i

    def __getitem__(self, j: Any) -> Any:
        return aref(self.a, self.i, j)

    def __setitem__(self, j: Any, value: Any) -> None:
        aset(self.a, self.i, j, value)


class _NotMatrix:
    __slots__ = ("a",)

    def __init__(self, a: Any) -> None:
        self.a = a

    def __getitem__(self, i: Any) -> _Row:
        return _Row(self.a, i)


class _NotVector:
    __slots__ = ("a",)

    def __init__(self, a: Any) -> None:
        self.a = a

    def __getitem__(self, i: Any) -> Any:
        return aref(self.a, i)

    def __setitem__(self, i: Any, value: Any) -> None:
        aset(self.a, i, value)


def array_row(a: Any, rows: Any, i: Any) -> Any:
    """Row I of the matrix A (whose rows are ROWS), or a stand-in taking subscripts the general way."""
    if type(rows) is list and type(i) is int and 0 <= i < len(rows):
        return rows[i]
    return _Row(a, i)


def array_shape(a: Any) -> tuple[Any, Any]:
    """What compiled code keeps of an array it indexes: its vector storage and its rows.

    For an array of another rank (or something else) it keeps stand-ins that
    send each subscript to the general :func:`aref`, with its errors.
    """
    if type(a) is LispArray:
        if a.rows is not None:
            return _NotVector(a), a.rows
        if len(a.dims) == 1:
            return a.data, _NotMatrix(a)
    return _NotVector(a), _NotMatrix(a)


builtin("AREF")(aref)
builtin("(SETF AREF)")(aset)
builtin("SVREF")(aref1)
builtin("(SETF SVREF)")(aset1)
@builtin("ROW-MAJOR-AREF")
def row_major_aref(a: Any, i: Any) -> Any:
    arr = _array(a, "row-major-aref")
    k = index_arg(i, "row-major-aref")
    if k >= _total(arr):
        raise LispRuntimeError(f"row-major-aref: index {k} is out of bounds", condition_type="TYPE-ERROR")
    return arr.flat_get(k)


def _total(a: LispArray) -> int:
    n = 1
    for d in a.dims:
        n *= d
    return n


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
builtin("ARRAY-TOTAL-SIZE")(lambda a: _total(_array(a, "array-total-size")))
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
        arr.set_dims((len(arr.data),))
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
