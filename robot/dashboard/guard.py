"""Which requests the dashboard obeys: its own page's, never another origin's.

A browser sends a request to any address a page names, with no token when
tokens are off (the loopback default), so a page from anywhere could
dispatch a task by auto-submitting a form to ``127.0.0.1``.  What tells the
dashboard's own page from another is what the browser adds and a page
cannot forge:

* ``Host``, on every route: one of the names the dashboard serves (the
  address it listens on, ``localhost`` when that is loopback or every
  address, an IP literal when it listens on every address, and the names an
  operator adds with ``--dashboard-allow-host``).  A page that reaches
  loopback by DNS rebinding sends its own name here, so it is refused, and
  so it reads nothing either.
* ``Origin``, on the operator's requests: the same origin as ``Host``
  (``http://``, or ``https://`` through a TLS proxy).  A
  request without one is not a browser's (a browser sends it on every
  POST) and needs an operator token, so only a dashboard with tokens
  accepts it (the token is then checked as any other).
* ``Content-Type: application/json``, on the operator's requests: a form
  (``text/plain``, ``application/x-www-form-urlencoded``,
  ``multipart/form-data``) is what a cross-origin page can send without
  asking, and JSON is what a form cannot.

Each refusal is a sentence for a 403.  The JSON body is then bounded in
nesting (:func:`json_depth_exceeds`) before it is parsed, so a deep body is
a 400, never a ``RecursionError``.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable
from urllib.parse import urlsplit

__all__ = ["HostNames", "MAX_JSON_DEPTH", "content_type_refusal", "json_depth_exceeds", "origin_refusal",
           "split_host"]

#: The deepest nesting of arrays and objects a body may have (the page's bodies are one level deep).
MAX_JSON_DEPTH = 16
_WILDCARDS = ("", "0.0.0.0", "::")
_FORM_HINT = "a form or another site's page"


def _ip(name: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(name)
    except ValueError:
        return None


def split_host(value: str) -> tuple[str, int | None] | None:
    """``name[:port]`` or ``[v6][:port]`` as (lower-case name, port or None); None when it is neither."""
    value = value.strip()
    if value.startswith("["):
        name, close, rest = value[1:].partition("]")
        if not close or (rest and not rest.startswith(":")):
            return None
        port_text = rest[1:] if rest else ""
    elif value.count(":") == 1:
        name, _, port_text = value.partition(":")
    elif ":" in value:                       # a bare IPv6 literal is not a Host header
        return None
    else:
        name, port_text = value, ""
    name = name.rstrip(".").lower()
    if not name or (port_text and not port_text.isdigit()) or (port_text and int(port_text) > 65535):
        return None
    return name, int(port_text) if port_text else None


class HostNames:
    """The names a dashboard listening on ``bound`` answers to: :meth:`refusal` says why a ``Host`` is not one."""

    def __init__(self, bound: str, extra: Iterable[str] = ()) -> None:
        bound = bound.strip("[]").lower()
        self.wildcard = bound in _WILDCARDS
        address = _ip(bound)
        self.names = {bound} if bound and not self.wildcard else set()
        if self.wildcard or bound == "localhost" or (address is not None and address.is_loopback):
            self.names |= {"localhost", "127.0.0.1", "::1"}
        self.names |= {name.strip().strip("[]").rstrip(".").lower() for name in extra if name.strip()}

    def allows(self, name: str) -> bool:
        # Any IP literal when every address is served: rebinding needs a name the attacker owns, never an IP.
        return name in self.names or (self.wildcard and _ip(name) is not None)

    def refusal(self, host: str | None) -> str | None:
        """None for a ``Host`` header naming this dashboard; else the reason, for a 403."""
        if not host:
            return "forbidden: expected a Host header naming this dashboard, found none"
        parsed = split_host(host)
        if parsed is None:
            return f"forbidden: expected a Host header such as 127.0.0.1:8080, found {host[:80]!r}"
        if not self.allows(parsed[0]):
            shown = ", ".join(sorted(self.names)) or "an IP address"
            return (f"forbidden: expected a Host this dashboard serves ({shown}; add one with "
                    f"--dashboard-allow-host NAME), found {parsed[0][:80]!r}")
        return None


def origin_refusal(origin: str | None, host: str, tokens: bool) -> str | None:
    """None when ``Origin`` is this dashboard's own (``http://`` + its ``Host``), or absent with ``tokens``."""
    if origin is None:
        if tokens:
            return None                      # not a browser's request: the operator's token decides
        return ("forbidden: expected an Origin header of this dashboard (its page sends one); a client without one "
                "needs an operator token, and this dashboard has no operators' tokens (--dashboard-token-file)")
    mine = split_host(host)
    try:
        parts = urlsplit(origin.strip()) if origin.strip() != "null" else None
    except ValueError:                       # such as an unclosed IPv6 bracket
        parts = None
    theirs = None
    if parts is not None and parts.scheme in ("http", "https") and parts.netloc and not parts.path:
        theirs = split_host(parts.netloc)
    if theirs is not None and mine is not None and parts is not None:
        # https too: behind a TLS proxy (docs/security.md) the page's origin is https://NAME, the Host NAME.
        default = 80 if parts.scheme == "http" else 443
        if theirs[0] == mine[0] and (theirs[1] or default) == (mine[1] or default):
            return None
    return f"forbidden: expected a request from this dashboard's own page (http://{host[:80]}), found Origin " \
           f"{origin[:80]!r} ({_FORM_HINT})"


def content_type_refusal(content_type: str | None) -> str | None:
    """None for ``application/json`` (with or without parameters); else the reason, for a 403."""
    mime = (content_type or "").split(";", 1)[0].strip().lower()
    if mime == "application/json":
        return None
    return f"forbidden: expected Content-Type: application/json, found {mime[:60] or 'none'!r} ({_FORM_HINT})"


def json_depth_exceeds(text: str, limit: int = MAX_JSON_DEPTH) -> bool:
    """Whether ``text`` nests arrays and objects deeper than ``limit``, brackets inside strings not counted.

    One pass over the text, so the check costs what reading it costs; malformed text is left to the parser.
    """
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return True
        elif ch in "]}":
            depth -= 1
    return False
