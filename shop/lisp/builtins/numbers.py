"""Arithmetic with Common Lisp's number contagion, as SBCL computes it.

Rationals are exact (``int``, normalised ``Fraction``).  When a float meets a
rational, the rational is first converted to the float's format, then the
operation is done in that format (a single-float result is rounded to 32
bits after every operation, so sums print as SBCL's do).  Comparisons are
exact, as the standard requires (Python compares int, Fraction and float
exactly), and are those of :mod:`.terms`.  Integers are unbounded,
so ``*``, ``expt``, ``ash``, ``lcm`` and ratio arithmetic refuse a result
over ``MAX_INTEGER_BITS`` before computing it (one operation then takes a
tenth of a second at most), and charge a big result's bytes to the run's
memory cap, before computing it too (so 3,000 big powers stop at the cap).
"""

from __future__ import annotations

import math
import operator
import struct
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ...terms import SingleFloat
from ..errors import LispMemoryLimit, LispRuntimeError
from ..fuel import charge
from ..printer import brief_string
from ..values import NIL, T
from .registry import builtin
from .terms import COMPARISONS as _WHITELIST

__all__ = ["add2", "sub2", "mul2", "div2", "lt2", "gt2", "le2", "ge2", "num_eq2", "MAX_INTEGER_BITS",
           "check_number", "check_integer", "number_name"]

MAX_INTEGER_BITS = 1 << 19
"""Results above 2**MAX_INTEGER_BITS (64 KiB, 157,827 digits) are refused.

Python's division, ``isqrt`` and ``gcd`` are quadratic: at this size one
takes about 0.1 s, so a single operation cannot overrun a deadline much.
"""

_CHARGED_BITS = 4096
"""Results of more bits than this are charged to the memory cap by their size."""


def _charge_bits(bits: int, who: str) -> None:
    """Refuse a result of BITS bits over the size limit, and charge a big one, before it is computed."""
    if bits > MAX_INTEGER_BITS:
        raise LispMemoryLimit(f"{who}: the result would have more than {MAX_INTEGER_BITS} bits")
    if bits > _CHARGED_BITS:
        charge(bits // 8 + 32, f"{who}: an integer of {bits} bits")


def _ratio_bits(x: Any) -> int:
    if type(x) is int:
        return x.bit_length()
    if type(x) is Fraction:
        return x.numerator.bit_length() + x.denominator.bit_length()
    return 0

_FLOATS = (SingleFloat, float)


def number_name(x: Any) -> str:
    return brief_string(x)


def _type_error(who: str, what: str, x: Any) -> LispRuntimeError:
    return LispRuntimeError(f"{who}: expected {what}, found {number_name(x)}", condition_type="TYPE-ERROR")


def check_number(x: Any, who: str) -> Any:
    t = type(x)
    if t is int or t is SingleFloat or t is float or t is Fraction:
        return x
    raise _type_error(who, "a number", x)


def check_integer(x: Any, who: str) -> int:
    if type(x) is int:
        return x
    raise _type_error(who, "an integer", x)


def _norm(r: Any) -> Any:
    if type(r) is Fraction and r.denominator == 1:
        return int(r)
    return r


def _finite(r: float, who: str) -> float:
    if math.isinf(r) or math.isnan(r):
        raise LispRuntimeError(f"{who}: floating-point overflow or invalid operation")
    return r


_PACK_F = struct.Struct("<f")
_PACK_I = struct.Struct("<i")


def _single_step(x: float, up: bool) -> float:
    """The single-float next to X (towards +inf with UP)."""
    bits = _PACK_I.unpack(_PACK_F.pack(x))[0]
    if x == 0:
        bits = 1 if up else -0x7FFFFFFF
    elif (x > 0) == up:
        bits += 1
    else:
        bits -= 1
    return float(_PACK_F.unpack(_PACK_I.pack(bits))[0])


def _binary_ratio(x: Fraction, bits: int) -> Fraction | None:
    """SBCL's value for a ratio with a power-of-two denominator, in a float of BITS mantissa bits.

    SBCL rounds such a ratio on its first bit below the mantissa alone
    (ties to even, the bits after it ignored), so 12631976 3/4 becomes
    12631976.0 as a single-float where correct rounding gives 12631977.0.
    Other ratios, and integers, round correctly.  None when no bits are lost.
    """
    d = x.denominator
    if d & (d - 1):
        return None
    n = abs(x.numerator)
    extra = n.bit_length() - bits
    if extra <= 0:
        return None
    m = n >> extra
    if (n >> (extra - 1)) & 1 and m & 1:
        m += 1
    value = Fraction(m << extra, d)
    return value if x > 0 else -value


def to_double(x: Any, who: str = "float") -> float:
    """X as a double-float, as SBCL converts it (see :func:`_binary_ratio`)."""
    if type(x) is Fraction:
        quirk = _binary_ratio(x, 53)
        if quirk is not None:
            x = quirk
    try:
        return float(x)
    except OverflowError:
        raise LispRuntimeError(f"{who}: {number_name(x)} is too large to be represented as a double-float",
                               condition_type="FLOATING-POINT-OVERFLOW") from None


def to_single(x: Any, who: str = "float") -> SingleFloat:
    """X as a single-float, rounded once to the nearest (ties to even), as SBCL converts."""
    t = type(x)
    if t is SingleFloat:
        return x  # type: ignore[no-any-return]
    if t is Fraction:
        quirk = _binary_ratio(x, 24)
        if quirk is not None:
            x = quirk
    try:
        d = float(x)
    except OverflowError:
        raise LispRuntimeError(f"{who}: {number_name(x)} is too large to be represented as a single-float",
                               condition_type="FLOATING-POINT-OVERFLOW") from None
    s = float(SingleFloat(d))
    if math.isinf(s):
        raise LispRuntimeError(f"{who}: {number_name(x)} is too large to be represented as a single-float",
                               condition_type="FLOATING-POINT-OVERFLOW")
    if t is float or (t is int and -(1 << 53) <= x <= (1 << 53)) or s == d:
        return SingleFloat(s)
    exact = Fraction(x)
    best = s
    best_err = abs(Fraction(s) - exact)
    for c in (_single_step(s, True), _single_step(s, False)):
        if math.isinf(c):
            continue
        err = abs(Fraction(c) - exact)
        if err < best_err or (err == best_err and _PACK_I.unpack(_PACK_F.pack(c))[0] % 2 == 0):
            best, best_err = c, err
    return SingleFloat(best)


def _generic(a: Any, b: Any, op: Callable[[Any, Any], Any], who: str) -> Any:
    """A binary operation with contagion; the rational case exact."""
    ta, tb = type(a), type(b)
    check_number(a, who)
    check_number(b, who)
    if ta is float or tb is float:
        return _finite(float(op(to_double(a, who), to_double(b, who))), who)
    if ta is SingleFloat or tb is SingleFloat:
        x = a if ta is SingleFloat else to_single(a, who)
        y = b if tb is SingleFloat else to_single(b, who)
        return _finite(SingleFloat(op(float(x), float(y))), who)
    if ta is Fraction or tb is Fraction:  # a ratio's parts grow as a product's
        _charge_bits(_ratio_bits(a) + _ratio_bits(b), who)
    return _norm(op(a, b))


_HUGE = 1 << _CHARGED_BITS


def add2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        r = a + b
        if -_HUGE < r < _HUGE:
            return r
        _charge_bits(r.bit_length(), "+")
        return r
    return _generic(a, b, operator.add, "+")


def sub2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        r = a - b
        if -_HUGE < r < _HUGE:
            return r
        _charge_bits(r.bit_length(), "-")
        return r
    return _generic(a, b, operator.sub, "-")


def _big_product(a: int, b: int) -> None:
    _charge_bits(a.bit_length() + b.bit_length(), "*")


def mul2(a: Any, b: Any) -> Any:
    if type(a) is int and type(b) is int:
        if -0x100000000 < a < 0x100000000 and -0x100000000 < b < 0x100000000:
            return a * b
        _big_product(a, b)
        return a * b
    return _generic(a, b, operator.mul, "*")


def _divide(a: Any, b: Any) -> Any:
    if type(a) in _FLOATS or type(b) in _FLOATS:
        if b == 0:
            raise LispRuntimeError("/: division by zero", condition_type="DIVISION-BY-ZERO")
        return a / b
    if b == 0:
        raise LispRuntimeError("/: division by zero", condition_type="DIVISION-BY-ZERO")
    return Fraction(a) / Fraction(b)


def div2(a: Any, b: Any) -> Any:
    return _generic(a, b, _divide, "/")


@builtin("+")
def plus(*args: Any) -> Any:
    if not args:
        return 0
    acc = check_number(args[0], "+")
    for x in args[1:]:
        acc = add2(acc, x)
    return acc


@builtin("*")
def times(*args: Any) -> Any:
    if not args:
        return 1
    acc = check_number(args[0], "*")
    for x in args[1:]:
        acc = mul2(acc, x)
    return acc


@builtin("-")
def minus(first: Any, *rest: Any) -> Any:
    if not rest:
        return sub2(0, first) if type(first) is not SingleFloat and type(first) is not float else type(first)(-first)
    acc = first
    for x in rest:
        acc = sub2(acc, x)
    return acc


@builtin("/")
def divide(first: Any, *rest: Any) -> Any:
    if not rest:
        return div2(1, first)
    acc = first
    for x in rest:
        acc = div2(acc, x)
    return acc


@builtin("1+")
def one_plus(x: Any) -> Any:
    return add2(x, 1)


@builtin("1-")
def one_minus(x: Any) -> Any:
    return sub2(x, 1)


def _cmp2(op: Callable[[Any, Any], bool], who: str) -> Callable[[Any, Any], bool]:
    def compare(a: Any, b: Any) -> bool:
        check_number(a, who)
        check_number(b, who)
        return op(a, b)

    return compare


lt2 = _cmp2(operator.lt, "<")
gt2 = _cmp2(operator.gt, ">")
le2 = _cmp2(operator.le, "<=")
ge2 = _cmp2(operator.ge, ">=")
num_eq2 = _cmp2(operator.eq, "=")


def _reuse(name: str) -> None:
    fn = _WHITELIST[name]

    def compare(*args: Any) -> Any:
        if not args:
            raise LispRuntimeError(f"{name}: expected at least one argument")
        try:
            return fn(*args)
        except Exception as e:  # the whitelist's ShopEvalError for a non-number
            raise LispRuntimeError(str(e)) from None

    builtin(name)(compare)


for _name in ("<", ">", "<=", ">=", "=", "/=", "MAX", "MIN"):
    _reuse(_name)


@builtin("ABS")
def lisp_abs(x: Any) -> Any:
    check_number(x, "abs")
    return type(x)(abs(x)) if type(x) is SingleFloat else abs(x)


@builtin("FLOAT")
def lisp_float(x: Any, proto: Any = None) -> Any:
    check_number(x, "float")
    if proto is not None:
        check_number(proto, "float")
    if type(proto) is float:
        return _finite(to_double(x), "float")
    if type(x) in _FLOATS:
        return x
    return to_single(x)


# -- division with remainder ---------------------------------------------------------

def _format_of(a: Any, b: Any) -> type | None:
    if type(a) is float or type(b) is float:
        return float
    if type(a) is SingleFloat or type(b) is SingleFloat:
        return SingleFloat
    return None


def _in_format(x: Any, fmt: type) -> Any:
    return to_double(x) if fmt is float else to_single(x)


def _truncate(x: Any, d: Any, who: str) -> tuple[Any, Any]:
    """The quotient rounded towards zero and the remainder (in the float format, if any)."""
    check_number(x, who)
    check_number(d, who)
    if d == 0:
        raise LispRuntimeError(f"{who}: division by zero", condition_type="DIVISION-BY-ZERO")
    fmt = _format_of(x, d)
    if fmt is None:
        q = math.trunc(Fraction(x) / Fraction(d))
        return q, _norm(x - q * d)
    fx, fd = _in_format(x, fmt), _in_format(d, fmt)
    if math.isinf(fx) or math.isnan(fx):
        raise LispRuntimeError(f"{who}: cannot truncate {number_name(x)}")
    # the float division (rounded to the format), truncated, as SBCL computes the quotient
    q = math.trunc(_finite(fmt(float(fx) / float(fd)), who))
    return q, fmt(_finite(fx - fmt(_in_format(q, fmt) * fd), who))


def _floor(x: Any, d: Any = 1) -> tuple[Any, Any]:
    q, r = _truncate(x, d, "floor")
    if r != 0 and ((d < 0 and x > 0) or (d > 0 and x < 0)):
        return q - 1, add2(r, _in_format(d, type(r)) if type(r) in _FLOATS else d)
    return q, r


def _ceiling(x: Any, d: Any = 1) -> tuple[Any, Any]:
    q, r = _truncate(x, d, "ceiling")
    if r != 0 and ((d < 0 and x < 0) or (d > 0 and x > 0)):
        return q + 1, sub2(r, _in_format(d, type(r)) if type(r) in _FLOATS else d)
    return q, r


def _round(x: Any, d: Any = 1) -> tuple[Any, Any]:
    q, r = _truncate(x, d, "round")
    if r == 0:
        return q, r
    dd = _in_format(d, type(r)) if type(r) in _FLOATS else d
    thresh = Fraction(abs(d)) / 2
    if r > thresh or (r == thresh and q % 2):
        return (q - 1, add2(r, dd)) if d < 0 else (q + 1, sub2(r, dd))
    if r < -thresh or (r == -thresh and q % 2):
        return (q + 1, sub2(r, dd)) if d < 0 else (q - 1, add2(r, dd))
    return q, r


def _register_quotient(name: str, values: Callable[..., tuple[Any, Any]]) -> None:
    def mv(x: Any, d: Any = 1) -> tuple[Any, Any]:
        return values(x, d)

    def primary(x: Any, d: Any = 1) -> Any:
        return values(x, d)[0]

    builtin(name, mv=mv)(primary)

    def float_mv(x: Any, d: Any = 1) -> tuple[Any, Any]:
        q, r = values(x, d)
        fmt = _format_of(x, d) or SingleFloat
        return _in_format(q, fmt), r

    def float_primary(x: Any, d: Any = 1) -> Any:
        return float_mv(x, d)[0]

    builtin("F" + name, mv=float_mv)(float_primary)


_register_quotient("FLOOR", _floor)
_register_quotient("CEILING", _ceiling)
_register_quotient("TRUNCATE", lambda x, d=1: _truncate(x, d, "truncate"))
_register_quotient("ROUND", _round)


@builtin("MOD")
def lisp_mod(x: Any, d: Any) -> Any:
    return _floor(x, d)[1]


@builtin("REM")
def lisp_rem(x: Any, d: Any) -> Any:
    return _truncate(x, d, "rem")[1]


# -- powers, roots, transcendental functions -----------------------------------------

def _as_double(x: Any, who: str) -> float:
    """X as a double for a transcendental function (a rational converts directly, as SBCL's do)."""
    return to_double(x, who)


def _result(fmt: type, v: float, who: str) -> Any:
    _finite(v, who)
    r = fmt(v)
    return _finite(r, who) if fmt is SingleFloat else r


@builtin("EXPT")
def expt(base: Any, power: Any) -> Any:
    check_number(base, "expt")
    check_number(power, "expt")
    if type(power) is int and type(base) in (int, Fraction):
        if power < 0:
            if base == 0:
                raise LispRuntimeError("expt: division by zero", condition_type="DIVISION-BY-ZERO")
            return div2(1, expt(base, -power))
        if base not in (0, 1, -1):
            bits = _ratio_bits(base)
            if bits * power > MAX_INTEGER_BITS:  # (a product first: a huge power never reaches pow)
                raise LispMemoryLimit(f"expt: the power would have more than {MAX_INTEGER_BITS} bits")
            _charge_bits(bits * power, "expt")
        return _norm(base ** power)
    fmt = _format_of(base, power) or SingleFloat
    b, p = _as_double(base, "expt"), _as_double(power, "expt")
    if type(power) is int and power == 0:
        return fmt(1.0)
    if b < 0 and not p.is_integer():
        raise LispRuntimeError("expt: a negative base to a fractional power is complex, which is not supported")
    if b == 0 and p < 0:
        raise LispRuntimeError("expt: division by zero", condition_type="DIVISION-BY-ZERO")
    try:
        return _result(fmt, math.pow(b, p), "expt")
    except (OverflowError, ValueError):
        raise LispRuntimeError("expt: floating-point overflow", condition_type="FLOATING-POINT-OVERFLOW") from None


def _unary_float(name: str, fn: Callable[[float], float], domain: Callable[[float], bool] | None = None) -> None:
    who = name.lower()

    def apply(x: Any) -> Any:
        check_number(x, who)
        fmt = float if type(x) is float else SingleFloat
        v = _as_double(x, who)
        if domain is not None and not domain(v):
            raise LispRuntimeError(f"{who}: {number_name(x)} is outside the real domain "
                                   "(complex results are not supported)")
        try:
            return _result(fmt, fn(v), who)
        except (OverflowError, ValueError):
            raise LispRuntimeError(f"{who}: floating-point overflow or invalid operation") from None

    builtin(name)(apply)


_unary_float("SQRT", math.sqrt, lambda v: v >= 0)
_unary_float("EXP", math.exp)
_unary_float("SIN", math.sin)
_unary_float("COS", math.cos)
_unary_float("TAN", math.tan)
_unary_float("ASIN", math.asin, lambda v: -1 <= v <= 1)
_unary_float("ACOS", math.acos, lambda v: -1 <= v <= 1)


@builtin("ATAN")
def atan(y: Any, x: Any = None) -> Any:
    check_number(y, "atan")
    if x is None:
        return _result(float if type(y) is float else SingleFloat, math.atan(_as_double(y, "atan")), "atan")
    check_number(x, "atan")
    fmt = _format_of(y, x) or SingleFloat
    return _result(fmt, math.atan2(_as_double(y, "atan"), _as_double(x, "atan")), "atan")


@builtin("LOG")
def log(x: Any, base: Any = None) -> Any:
    check_number(x, "log")
    v = _as_double(x, "log")
    if v <= 0:
        raise LispRuntimeError(f"log: {number_name(x)} has no real logarithm (complex results are not supported)")
    if base is None:
        return _result(float if type(x) is float else SingleFloat, math.log(v), "log")
    check_number(base, "log")
    b = _as_double(base, "log")
    if b <= 0 or b == 1:
        raise LispRuntimeError(f"log: {number_name(base)} is not a usable base")
    fmt = _format_of(x, base) or SingleFloat
    return _result(fmt, math.log(v) / math.log(b), "log")


@builtin("ISQRT")
def isqrt(n: Any) -> int:
    if type(n) is not int or n < 0:
        raise _type_error("isqrt", "a non-negative integer", n)
    return math.isqrt(n)


@builtin("SIGNUM")
def signum(x: Any) -> Any:
    check_number(x, "signum")
    s = (x > 0) - (x < 0)
    return type(x)(float(s)) if type(x) in _FLOATS else s


@builtin("GCD")
def gcd(*args: Any) -> int:
    return math.gcd(*(check_integer(a, "gcd") for a in args)) if args else 0


@builtin("LCM")
def lcm(*args: Any) -> int:
    ints = [check_integer(a, "lcm") for a in args]
    _charge_bits(sum(i.bit_length() for i in ints), "lcm")
    return math.lcm(*ints) if ints else 1


@builtin("NUMERATOR")
def numerator(x: Any) -> int:
    if type(x) is int:
        return x
    if type(x) is Fraction:
        return x.numerator
    raise _type_error("numerator", "a rational", x)


@builtin("DENOMINATOR")
def denominator(x: Any) -> int:
    if type(x) is int:
        return 1
    if type(x) is Fraction:
        return x.denominator
    raise _type_error("denominator", "a rational", x)


@builtin("RATIONAL")
def rational(x: Any) -> Any:
    check_number(x, "rational")
    return _norm(Fraction(x)) if type(x) in _FLOATS else x


@builtin("ASH")
def ash(n: Any, count: Any) -> int:
    i = check_integer(n, "ash")
    c = check_integer(count, "ash")
    if c > 0 and i:
        if c > MAX_INTEGER_BITS:
            raise LispMemoryLimit(f"ash: the result would have more than {MAX_INTEGER_BITS} bits")
        _charge_bits(i.bit_length() + c, "ash")
    return i << c if c >= 0 else i >> -c


def _bitwise(name: str, op: Callable[[int, int], int], unit: int) -> None:
    def apply(*args: Any) -> int:
        acc = unit
        for a in args:
            acc = op(acc, check_integer(a, name.lower()))
        return acc

    builtin(name)(apply)


_bitwise("LOGAND", operator.and_, -1)
_bitwise("LOGIOR", operator.or_, 0)
_bitwise("LOGXOR", operator.xor, 0)


@builtin("LOGNOT")
def lognot(n: Any) -> int:
    return ~check_integer(n, "lognot")


@builtin("LOGBITP")
def logbitp(index: Any, n: Any) -> Any:
    return T if (check_integer(n, "logbitp") >> check_integer(index, "logbitp")) & 1 else NIL


@builtin("INTEGER-LENGTH")
def integer_length(n: Any) -> int:
    m = check_integer(n, "integer-length")
    return (m if m >= 0 else ~m).bit_length()


# -- predicates ------------------------------------------------------------------------

def _pred(name: str, test: Callable[[Any], bool], what: str | None = None) -> None:
    def apply(x: Any) -> Any:
        if what == "number":
            check_number(x, name.lower())
        elif what == "integer":
            check_integer(x, name.lower())
        return T if test(x) else NIL

    builtin(name)(apply)


_pred("ZEROP", lambda x: x == 0, "number")
_pred("PLUSP", lambda x: x > 0, "number")
_pred("MINUSP", lambda x: x < 0, "number")
_pred("EVENP", lambda x: x % 2 == 0, "integer")
_pred("ODDP", lambda x: x % 2 == 1, "integer")
_pred("NUMBERP", lambda x: type(x) in (int, Fraction, SingleFloat, float))
_pred("REALP", lambda x: type(x) in (int, Fraction, SingleFloat, float))
_pred("INTEGERP", lambda x: type(x) is int)
_pred("RATIONALP", lambda x: type(x) is int or type(x) is Fraction)
_pred("FLOATP", lambda x: type(x) in _FLOATS)
_pred("COMPLEXP", lambda x: False)
