"""TLS for CLAMR links: the ``ssl`` contexts each side needs, made from files, with one-line errors.

The server proves itself with a certificate and key, and may require a
client certificate signed by a CA it names (mutual TLS); the client trusts
a CA and may present its own certificate.  TLS 1.2 is the oldest version
either side accepts.  The handshake itself is asyncio's (``ssl=`` on
:func:`clamr.aio.serve` and :meth:`clamr.aio.ClamrClient.connect`).
"""

from __future__ import annotations

import ssl
from pathlib import Path

from ..errors import CredentialsError

__all__ = ["server_context", "client_context", "tls_failure"]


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


def tls_failure(exc: BaseException) -> str | None:
    """A person's words for a TLS failure (an untrusted certificate, a refused one), or None if ``exc`` is not one."""
    if isinstance(exc, ssl.SSLCertVerificationError):
        return f"the peer's certificate is not trusted: {exc.verify_message or exc.reason}"
    if isinstance(exc, ssl.SSLError):
        reason = exc.reason or str(exc)
        if "CERTIFICATE" in reason.upper():
            return f"the TLS handshake failed over a certificate ({reason.lower().replace('_', ' ')})"
        return f"the TLS handshake failed ({reason.lower().replace('_', ' ')})"
    return None
