"""The s-expression codec: one message <-> one line of UTF-8 text.

The reader is a single regular-expression tokenizer and an explicit stack
(no recursion, so deep input cannot blow the Python stack), with the
nesting depth checked as each ``(`` arrives.  It accepts only the small
subset of Lisp syntax CLAMR needs: lists, strict symbols, keywords,
decimal integers and floats, and double-quoted strings.  Everything else the
Lisp reader would do (``#.``, quotes, ``|escapes|``, package prefixes,
comments, dotted pairs) is refused with a reason: nothing received is ever
evaluated.

The writer produces the canonical form: single spaces between elements,
envelope keywords in the order of :data:`ENVELOPE_ORDER`, speech acts upper
case, symbols spelled as built.  ``decode(encode(m)) == m`` for every
message ``m``.
"""

from __future__ import annotations

import re
from typing import Final

from .errors import DecodeError, ValidationError
from .model import (
    COMPLEX_KEYS,
    ENVELOPE_KEYS,
    AnyMessage,
    Conditional,
    Message,
    Performative,
    Sequence,
)
from .symbols import KEYWORD_PATTERN, SYMBOL_PATTERN, Keyword, Symbol
from .values import MAX_INT_DIGITS, Params, Value

__all__ = [
    "DEFAULT_MAX_DEPTH",
    "encode",
    "encode_text",
    "encode_value",
    "decode",
    "decode_value",
]

#: Deepest parenthesis nesting the decoder accepts by default.  The paper's
#: request is 4 deep; each complex wrapper adds 2.
DEFAULT_MAX_DEPTH: Final = 64

_TOKEN: Final = re.compile(
    r"""(\s+)"""                      # 1 whitespace
    r"""|(\()"""                      # 2 open
    r"""|(\))"""                      # 3 close
    r'''|("[^"\\]*(?:\\.[^"\\]*)*")'''  # 4 string
    r"""|([^\s()"]+)"""               # 5 atom
    r"""|(.)""",                      # 6 anything else (an unterminated string)
    re.S,
)
_INT: Final = re.compile(r"[+-]?[0-9]+")
_FLOAT: Final = re.compile(r"[+-]?[0-9]+\.[0-9]+(?:[eE][+-]?[0-9]+)?|[+-]?[0-9]+[eE][+-]?[0-9]+")
_UNESCAPE: Final = re.compile(r"\\(.)", re.S)
_MAX_NUMBER_CHARS: Final = MAX_INT_DIGITS + 12


# --------------------------------------------------------------------------- reading

def _atom_error(text: str, column: int) -> DecodeError:
    shown = text[:40]
    if text.startswith("#"):
        why = f"'#' reader macros are not allowed, found {shown!r}"
    elif any(c in text for c in "'`,"):
        why = f"quote, backquote and comma are not allowed, found {shown!r}"
    elif "|" in text or "\\" in text:
        why = f"symbol escapes ('|' and '\\\\') are not allowed, found {shown!r}"
    elif ";" in text:
        why = f"comments are not allowed, found {shown!r}"
    elif text == ".":
        why = "dotted pairs are not allowed, found '.'"
    elif ":" in text:
        why = f"package prefixes and bad keywords are not allowed, found {shown!r}"
    elif text[0] in "+-0123456789." and len(text) > _MAX_NUMBER_CHARS:
        why = f"expected a number of at most {MAX_INT_DIGITS} digits, found {len(text)} characters"
    else:
        why = (
            "expected a symbol (letter first, then letters, digits, '_' or '-'), "
            f"a keyword, a number or a string, found {shown!r}"
        )
    return DecodeError(why, "MALFORMED", column)


def _atom(text: str, column: int, cache: dict[str, Value]) -> Value:
    hit = cache.get(text)
    if hit is not None:
        return hit
    first = text[0]
    value: Value
    if first == ":":
        if KEYWORD_PATTERN.fullmatch(text) is None:
            raise _atom_error(text, column)
        value = Keyword._trusted(text[1:])
    elif first in "+-0123456789" and len(text) <= _MAX_NUMBER_CHARS and (
        _INT.fullmatch(text) or _FLOAT.fullmatch(text)
    ):
        if _INT.fullmatch(text):
            if len(text.lstrip("+-")) > MAX_INT_DIGITS:
                raise DecodeError(
                    f"expected an integer of at most {MAX_INT_DIGITS} digits, found {len(text)} characters",
                    "MALFORMED",
                    column,
                )
            value = int(text)
        else:
            f = float(text)
            if f in (float("inf"), float("-inf")):
                raise DecodeError(f"expected a finite float, found {text[:40]!r}", "MALFORMED", column)
            value = f
    elif SYMBOL_PATTERN.fullmatch(text) is not None:
        value = Symbol._trusted(text)
    else:
        raise _atom_error(text, column)
    cache[text] = value
    return value


def _string(token: str, column: int) -> str:
    body = token[1:-1]
    if "\\" in body:
        body = _UNESCAPE.sub(r"\1", body)
    if "\r" in body or "\n" in body:
        raise DecodeError("expected a string without CR or LF, found one", "MALFORMED", column)
    return body


#: Atoms already classified, shared across calls (values are immutable).
#: Bounded: cleared when full, so hostile input cannot grow it.
_ATOM_CACHE: Final[dict[str, Value]] = {}
_ATOM_CACHE_MAX: Final = 4096


def read_sexpr(text: str, max_depth: int = DEFAULT_MAX_DEPTH) -> tuple[Value, ...]:
    """Read exactly one list from ``text``; raise :class:`DecodeError` otherwise.

    Lines without strings take a fast path (tokenising with ``str.split``);
    any error there is re-diagnosed by the exact path, which knows columns.
    """
    if '"' not in text:
        try:
            return _read_fast(text, max_depth)
        except DecodeError:
            pass
    return _read_exact(text, max_depth)


def _read_fast(text: str, max_depth: int) -> tuple[Value, ...]:
    tokens = text.replace("(", " ( ").replace(")", " ) ").split()
    if len(_ATOM_CACHE) > _ATOM_CACHE_MAX:
        _ATOM_CACHE.clear()
    cache = _ATOM_CACHE
    stack: list[list[Value]] = []
    current: list[Value] = []
    last = len(tokens) - 1
    if last < 1 or tokens[0] != "(":
        raise DecodeError("not a simple list")
    for i, tok in enumerate(tokens):
        if tok == "(":
            if len(stack) >= max_depth:
                raise DecodeError("too deep")
            current = []
            stack.append(current)
        elif tok == ")":
            if not stack:
                raise DecodeError("unbalanced")
            done = tuple(stack.pop())
            if stack:
                current = stack[-1]
                current.append(done)
            elif i == last:
                return done
            else:
                raise DecodeError("trailing tokens")
        else:
            hit = cache.get(tok)
            current.append(hit if hit is not None else _atom(tok, 0, cache))
    raise DecodeError("unbalanced")


def _read_exact(text: str, max_depth: int) -> tuple[Value, ...]:
    stack: list[list[Value]] = []
    current: list[Value] | None = None
    result: tuple[Value, ...] | None = None
    cache: dict[str, Value] = {}
    for m in _TOKEN.finditer(text):
        kind = m.lastindex
        if kind == 1:
            continue
        if result is not None:
            raise DecodeError(
                f"expected one message per line, found more after column {m.start()}", "MALFORMED", m.start() + 1
            )
        if kind == 2:
            if len(stack) >= max_depth:
                raise DecodeError(f"expected nesting at most {max_depth} deep, found deeper", "TOO_DEEP", m.start() + 1)
            current = []
            stack.append(current)
        elif kind == 3:
            if not stack:
                raise DecodeError("unbalanced parentheses: ')' without '(': expected a '(' before it, found none",
                                  "MALFORMED", m.start() + 1)
            done = tuple(stack.pop())
            if stack:
                current = stack[-1]
                current.append(done)
            else:
                result = done
                current = None
        elif current is None:
            found = m.group()
            hint = " ('#' reader macros are not allowed)" if found.startswith("#") else ""
            raise DecodeError(
                f"expected '(' to start a message, found {found[:40]!r}{hint}", "MALFORMED", m.start() + 1
            )
        elif kind == 5:
            current.append(_atom(m.group(5), m.start() + 1, cache))
        elif kind == 4:
            current.append(_string(m.group(4), m.start() + 1))
        else:
            raise DecodeError("unterminated string: expected '\"' to close it, found the end of the text",
                              "MALFORMED", m.start() + 1)
    if stack:
        raise DecodeError(
            f"unbalanced parentheses: {len(stack)} '(' not closed: expected ')', found the end of the line",
            "MALFORMED", len(text) + 1
        )
    if result is None:
        raise DecodeError("expected a message, found an empty line", "MALFORMED", 1)
    return result


def _pairs(items: tuple[Value, ...], what: str) -> list[tuple[str, Value]]:
    if len(items) % 2:
        last = items[-1]
        raise DecodeError(f"expected keyword/value pairs in {what}, found {_show(last)} without a partner")
    pairs: list[tuple[str, Value]] = []
    seen: set[str] = set()
    for i in range(0, len(items), 2):
        key = items[i]
        if type(key) is not Keyword:
            raise DecodeError(f"expected a keyword in {what}, found {_show(key)}")
        name = key.name.lower()
        if name in seen:
            raise DecodeError(f"expected each keyword once in {what}, found :{name} twice")
        seen.add(name)
        pairs.append((name, items[i + 1]))
    return pairs


def _show(value: Value) -> str:
    text = encode_value(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _sym(value: Value, key: str) -> Symbol:
    if type(value) is not Symbol:
        raise DecodeError(f"expected a symbol after :{key}, found {_show(value)}")
    return value


def _ident(value: Value, key: str) -> Symbol | int:
    if isinstance(value, Symbol) or (isinstance(value, int) and not isinstance(value, bool)):
        return value
    raise DecodeError(f"expected a symbol or integer after :{key}, found {_show(value)}")


def _params_of(value: Value, key: str) -> Params:
    if type(value) is Symbol and value.upper == "NIL":
        return Params()
    if type(value) is not tuple:
        raise DecodeError(f"expected a list of keyword/value pairs after :{key}, found {_show(value)}")
    pairs = _pairs(value, f":{key}")
    return Params._trusted(pairs, dict(pairs))


def _build(form: tuple[Value, ...]) -> AnyMessage:
    if not form:
        raise DecodeError("expected a speech act at the head of the message, found ()", "MALFORMED")
    head = form[0]
    if type(head) is not Symbol:
        raise DecodeError(
            f"expected a speech act at the head of the message, found {_show(head)}", "UNKNOWN_SPEECH_ACT"
        )
    name = head.upper
    if name == "SEQUENCE":
        return _build_sequence(form)
    if name == "CONDITIONAL":
        return _build_conditional(form)
    try:
        perf = Performative(name)
    except ValueError:
        raise DecodeError(
            f"expected a speech act ({', '.join(p.value for p in Performative)}, SEQUENCE, CONDITIONAL), "
            f"found {head.name[:40]}",
            "UNKNOWN_SPEECH_ACT",
        ) from None
    fields: dict[str, object] = {}
    extra: list[tuple[str, Value]] = []
    for key, value in _pairs(form[1:], perf.value):
        if key in ENVELOPE_KEYS:
            if key == "params":
                fields["params"] = _params_of(value, key)
            elif key in ("id", "in-reply-to", "conversation-id"):
                fields[key.replace("-", "_")] = _ident(value, key)
            elif key == "reply-by":
                if type(value) is not int and type(value) is not float:
                    raise DecodeError(f"expected a number after :reply-by, found {_show(value)}")
                fields["reply_by"] = value
            else:
                fields[key] = _sym(value, key)
        else:
            extra.append((key, value))
    msg = object.__new__(Message)
    s = object.__setattr__
    s(msg, "performative", perf)
    for name_ in ("action", "sender", "receiver", "id", "in_reply_to", "conversation_id", "reply_by", "signal"):
        s(msg, name_, fields.get(name_))
    s(msg, "params", fields.get("params") or _EMPTY)
    s(msg, "extra", Params._trusted(extra, dict(extra)) if extra else _EMPTY)
    try:
        msg._check_shape()
    except ValidationError as exc:
        raise DecodeError(str(exc), "INVALID_MESSAGE") from None
    return msg


_EMPTY: Final = Params()


def _complex_envelope(
    form: tuple[Value, ...], what: str
) -> tuple[dict[str, object], list[tuple[str, Value]], dict[str, Value]]:
    fields: dict[str, object] = {}
    extra: list[tuple[str, Value]] = []
    parts: dict[str, Value] = {}
    for key, value in _pairs(form[1:], what):
        if key in ("sender", "receiver"):
            fields[key] = _sym(value, key)
        elif key in ("id", "conversation-id"):
            fields[key.replace("-", "_")] = _ident(value, key)
        elif key in COMPLEX_KEYS:
            parts[key] = value
        else:
            extra.append((key, value))
    return fields, extra, parts


def _sub(value: Value, key: str) -> AnyMessage:
    if type(value) is not tuple:
        raise DecodeError(f"expected a message after :{key}, found {_show(value)}")
    return _build(value)


def _build_sequence(form: tuple[Value, ...]) -> Sequence:
    fields, extra, parts = _complex_envelope(form, "SEQUENCE")
    for key in ("if", "then", "else"):
        if key in parts:
            raise DecodeError(f"expected :messages in a SEQUENCE, found :{key}")
    items = parts.get("messages")
    if type(items) is not tuple or not items:
        raise DecodeError("expected :messages with a non-empty list of messages in a SEQUENCE, found "
                          + ("none" if items is None else _show(items)))
    msgs = tuple(_sub(item, "messages") for item in items)
    try:
        return Sequence(msgs, extra=Params._trusted(extra, dict(extra)), **fields)  # type: ignore[arg-type]
    except ValidationError as exc:
        raise DecodeError(str(exc), "INVALID_MESSAGE") from None


def _build_conditional(form: tuple[Value, ...]) -> Conditional:
    fields, extra, parts = _complex_envelope(form, "CONDITIONAL")
    if "messages" in parts:
        raise DecodeError("expected :if, :then and :else in a CONDITIONAL, found :messages")
    if "if" not in parts or "then" not in parts:
        raise DecodeError("expected :if and :then in a CONDITIONAL, found "
                          + ("neither" if not parts else " and ".join(":" + k for k in parts)))
    then = _sub(parts["then"], "then")
    otherwise = _sub(parts["else"], "else") if "else" in parts else None
    try:
        return Conditional(parts["if"], then, otherwise, extra=Params._trusted(extra, dict(extra)), **fields)  # type: ignore[arg-type]
    except ValidationError as exc:
        raise DecodeError(str(exc), "INVALID_MESSAGE") from None


#: Python's UTF-8 decoding complaints about the byte at the error's start, as the end of a sentence.
_UTF8_PROBLEMS = {
    "invalid start byte": ", which cannot start a UTF-8 character",
    "invalid continuation byte": " starting a UTF-8 character that the next byte does not continue",
    "unexpected end of data": " starting a UTF-8 character that the line ends before completing",
}


def _bad_utf8(byte: int, reason: str) -> str:
    problem = _UTF8_PROBLEMS.get(reason, f", which is not valid UTF-8 here ({reason})")
    return f"expected UTF-8 text, found the byte 0x{byte:02x}{problem}"


def decode(line: bytes | str, *, max_depth: int = DEFAULT_MAX_DEPTH) -> AnyMessage:
    """Decode one line (with or without its ``\\n``) into a message.

    Raises :class:`~clamr.DecodeError` with ``kind`` and ``column`` saying
    what was wrong.  Keywords and speech acts are case-insensitive.

    >>> decode(b"(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)\\n").in_reply_to
    Symbol('r1-7')
    """
    if isinstance(line, (bytes, bytearray, memoryview)):
        try:
            text = bytes(line).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DecodeError(_bad_utf8(bytes(line)[exc.start], exc.reason), "BAD_UTF8", exc.start + 1) from None
    else:
        text = line
    if text.endswith("\n"):
        text = text[:-1]
        if text.endswith("\r"):
            text = text[:-1]
    if "\n" in text:
        raise DecodeError("expected one line, found a line feed inside", "MALFORMED", text.index("\n") + 1)
    return _build(read_sexpr(text, max_depth))


def decode_value(text: str, *, max_depth: int = DEFAULT_MAX_DEPTH) -> Value:
    """Decode a single value (an atom or a list), e.g. a plan step ``(!move r n1 n2)``."""
    stripped = text.strip()
    if stripped.startswith("("):
        return read_sexpr(stripped, max_depth)
    # An atom: read it inside a list so the same rules apply.
    form = read_sexpr("(" + stripped + ")", max_depth)
    if len(form) != 1:
        raise DecodeError(f"expected one value, found {len(form)}")
    return form[0]


# --------------------------------------------------------------------------- writing

def encode_value(value: Value) -> str:
    """The canonical text of one value."""
    t = type(value)
    if t is Symbol:
        return value.name  # type: ignore[union-attr]
    if t is tuple:
        return "(" + " ".join([encode_value(v) for v in value]) + ")"  # type: ignore[union-attr]
    if t is int:
        return str(value)
    if t is float:
        return repr(value)
    if t is str:
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'  # type: ignore[union-attr]
    if t is Keyword:
        return ":" + value.name  # type: ignore[union-attr]
    raise ValidationError(f"expected a value, found {t.__name__}")


def _encode_params(params: Params) -> str:
    return " ".join([f":{k} {encode_value(v)}" for k, v in params.items_tuple()])


def _ident_text(value: Symbol | int) -> str:
    return value.name if isinstance(value, Symbol) else str(value)


def encode_text(message: AnyMessage) -> str:
    """The canonical one-line text of a message, without the trailing newline."""
    t = type(message)
    if t is Message:
        m: Message = message  # type: ignore[assignment]
        parts = ["(" + m.performative.value]
        if m.sender is not None:
            parts.append(":sender " + m.sender.name)
        if m.receiver is not None:
            parts.append(":receiver " + m.receiver.name)
        if m.id is not None:
            parts.append(":id " + _ident_text(m.id))
        if m.in_reply_to is not None:
            parts.append(":in-reply-to " + _ident_text(m.in_reply_to))
        if m.conversation_id is not None:
            parts.append(":conversation-id " + _ident_text(m.conversation_id))
        if m.reply_by is not None:
            parts.append(":reply-by " + encode_value(m.reply_by))
        if m.signal is not None:
            parts.append(":signal " + m.signal.name)
        if m.action is not None:
            parts.append(":action " + m.action.name)
        if m.params:
            parts.append(":params (" + _encode_params(m.params) + ")")
        if m.extra:
            parts.append(_encode_params(m.extra))
        return " ".join(parts) + ")"
    if t is Sequence or t is Conditional:
        c: Sequence | Conditional = message  # type: ignore[assignment]
        parts = ["(SEQUENCE" if t is Sequence else "(CONDITIONAL"]
        if c.sender is not None:
            parts.append(":sender " + c.sender.name)
        if c.receiver is not None:
            parts.append(":receiver " + c.receiver.name)
        if c.id is not None:
            parts.append(":id " + _ident_text(c.id))
        if c.conversation_id is not None:
            parts.append(":conversation-id " + _ident_text(c.conversation_id))
        if isinstance(c, Sequence):
            parts.append(":messages (" + " ".join([encode_text(x) for x in c.messages]) + ")")
        else:
            parts.append(":if " + encode_value(c.condition))
            parts.append(":then " + encode_text(c.then))
            if c.otherwise is not None:
                parts.append(":else " + encode_text(c.otherwise))
        if c.extra:
            parts.append(_encode_params(c.extra))
        return " ".join(parts) + ")"
    raise ValidationError(f"expected a Message, Sequence or Conditional, found {t.__name__}")


def encode(message: AnyMessage) -> bytes:
    """The canonical wire form of a message: one UTF-8 line ending in ``\\n``.

    >>> encode(Message("ACK-LEDGE", sender="workstation", receiver="robot1", id="ws-31", in_reply_to="r1-7"))
    b'(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)\\n'
    """
    return (encode_text(message) + "\n").encode("utf-8")
