"""TLS for CLAMR links: the ``ssl`` contexts each side needs, made from files, with one-line errors.

The server proves itself with a certificate and key, and may require a
client certificate signed by a CA it names (mutual TLS); the client trusts
a CA and may present its own certificate.  TLS 1.2 is the oldest version
either side accepts.  The handshake itself is asyncio's (``ssl=`` on
:func:`clamr.aio.serve` and :meth:`clamr.aio.ClamrClient.connect`).
"""

from __future__ import annotations

import asyncio
import contextlib
import ssl
from pathlib import Path

from ..errors import CredentialsError

__all__ = ["server_context", "client_context", "tls_failure", "answered_in_plain_text", "speaks_tls"]

#: OpenSSL's reasons for a handshake whose peer answered with bytes that are no TLS record.
_PLAIN_REASONS = frozenset({"WRONG_VERSION_NUMBER", "PACKET_LENGTH_TOO_LONG", "RECORD_LAYER_FAILURE",
                            "UNKNOWN_PROTOCOL", "HTTP_REQUEST", "RECORD_LENGTH_MISMATCH"})


def _check_file(path: str | Path, what: str) -> None:
    if not Path(path).is_file():
        raise CredentialsError(f"expected {what} at {path}, found no such file")


def _load_chain(context: ssl.SSLContext, cert: str | Path, key: str | Path) -> None:
    _check_file(cert, "a PEM certificate")
    _check_file(key, "a PEM private key")
    try:
        context.load_cert_chain(str(cert), str(key))
    except (ssl.SSLError, OSError) as exc:
        raise CredentialsError(f"expected the certificate {cert} and the private key {key} to be PEM files that "
                               f"belong together, found: {exc.strerror or exc}") from exc


def _load_ca(context: ssl.SSLContext, ca: str | Path) -> None:
    _check_file(ca, "a PEM CA certificate")
    try:
        context.load_verify_locations(cafile=str(ca))
    except (ssl.SSLError, OSError) as exc:
        raise CredentialsError(f"expected {ca} to hold PEM CA certificates, found: {exc.strerror or exc}") from exc


def server_context(cert: str | Path, key: str | Path, client_ca: str | Path | None = None) -> ssl.SSLContext:
    """A server context; with ``client_ca``, a client without a certificate signed by it is refused."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    _load_chain(context, cert, key)
    if client_ca is not None:
        _load_ca(context, client_ca)
        context.verify_mode = ssl.CERT_REQUIRED
    return context


def client_context(ca: str | Path, cert: str | Path | None = None, key: str | Path | None = None) -> ssl.SSLContext:
    """A client context that trusts ``ca`` (and checks the server's name); ``cert``/``key``: our certificate."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    _load_ca(context, ca)
    if (cert is None) != (key is None):
        raise CredentialsError("expected a client certificate and its key together (--tls-cert and --tls-key), "
                               "found only one")
    if cert is not None and key is not None:
        _load_chain(context, cert, key)
    return context


def answered_in_plain_text(exc: BaseException) -> bool:
    """Whether a TLS handshake failed because the peer answered in plain text (a port without TLS)."""
    return isinstance(exc, ssl.SSLError) and not isinstance(exc, ssl.SSLCertVerificationError) \
        and (exc.reason or "") in _PLAIN_REASONS


async def speaks_tls(host: str, port: int, timeout_s: float = 3.0) -> bool:
    """Whether ``host:port`` answers a TLS handshake: asked when a plain connection was closed unanswered.

    A TLS server closes a connection whose first bytes are plain text
    without a word, which looks just like a peer that is down.  This second
    connection checks nothing of the certificate (it is closed at once,
    nothing is sent on it): it only tells a TLS port from a dead one.
    """
    probe = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    probe.check_hostname = False
    probe.verify_mode = ssl.CERT_NONE
    try:
        _reader, writer = await asyncio.wait_for(
            asyncio.open_connection(host, port, ssl=probe, server_hostname=host), timeout_s)
    except ssl.SSLError as exc:      # a TLS alert (a client certificate wanted, say) is TLS all the same
        return not answered_in_plain_text(exc)
    except (OSError, TimeoutError):
        return False
    writer.close()
    with contextlib.suppress(OSError, ssl.SSLError, TimeoutError):
        await asyncio.wait_for(writer.wait_closed(), timeout_s)
    return True


def tls_failure(exc: BaseException) -> str | None:
    """A person's words for a TLS failure (an untrusted certificate, a refused one), or None if ``exc`` is not one."""
    if answered_in_plain_text(exc):
        return "it answered in plain text: that port does not speak TLS"
    if isinstance(exc, ssl.SSLCertVerificationError):
        return f"the peer's certificate is not trusted: {exc.verify_message or exc.reason}"
    if isinstance(exc, ssl.SSLError):
        reason = exc.reason or str(exc)
        if "CERTIFICATE" in reason.upper():
            return f"the TLS handshake failed over a certificate ({reason.lower().replace('_', ' ')})"
        return f"the TLS handshake failed ({reason.lower().replace('_', ' ')})"
    return None
