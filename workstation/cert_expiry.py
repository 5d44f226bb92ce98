"""When the workstation's TLS certificate stops being valid, read from the certificate itself.

A certificate that has expired makes every robot's handshake fail, and one
about to expire will soon; the operator should hear of it at start-up, on
the log, not from the robots. Python's ``ssl`` loads a certificate without
saying when it ends, so the end date is read here from the certificate's
DER encoding (X.509: ``Certificate`` > ``tbsCertificate`` > ``validity`` >
``notAfter``), a handful of tag-length-value steps, without a new dependency.
"""

from __future__ import annotations

import datetime
import ssl
from pathlib import Path

from workstation.errors import WorkstationError

__all__ = ["not_after", "expiry_warning", "WARN_WITHIN_DAYS", "CertificateFormatError"]

#: A certificate ending within this many days is warned about.
WARN_WITHIN_DAYS = 7

_SEQUENCE, _UTC_TIME, _GENERALIZED_TIME, _VERSION_TAG = 0x30, 0x17, 0x18, 0xA0


class CertificateFormatError(WorkstationError, ValueError):
    """The file's first certificate is not the DER structure X.509 describes."""


def _element(data: bytes, pos: int) -> tuple[int, int, int]:
    """The tag, the start of the contents and the end of the DER element at ``pos``."""
    if pos + 2 > len(data):
        raise CertificateFormatError(f"expected a DER element at byte {pos}, found the end of the certificate")
    tag, length = data[pos], data[pos + 1]
    start = pos + 2
    if length & 0x80:
        count = length & 0x7F
        if count == 0 or count > 4 or start + count > len(data):
            raise CertificateFormatError(f"expected a DER length at byte {pos + 1}, found {length:#x}")
        length = int.from_bytes(data[start:start + count], "big")
        start += count
    if start + length > len(data):
        raise CertificateFormatError(f"expected {length} bytes of contents at byte {start}, found fewer")
    return tag, start, start + length


def _time(tag: int, text: str) -> datetime.datetime:
    if tag == _UTC_TIME:  # YYMMDDHHMMSSZ; years 50-99 are 19xx (RFC 5280)
        year = int(text[:2])
        text = f"{1900 + year if year >= 50 else 2000 + year}{text[2:]}"
    elif tag != _GENERALIZED_TIME:
        raise CertificateFormatError(f"expected a UTCTime or GeneralizedTime, found tag {tag:#x}")
    try:
        return datetime.datetime.strptime(text, "%Y%m%d%H%M%SZ").replace(tzinfo=datetime.UTC)
    except ValueError:
        raise CertificateFormatError(f"expected a time such as 20270101000000Z, found {text!r}") from None


def not_after(pem_file: Path) -> datetime.datetime:
    """When the first certificate in ``pem_file`` stops being valid (UTC)."""
    text = pem_file.read_text(encoding="ascii", errors="replace")
    begin, end = "-----BEGIN CERTIFICATE-----", "-----END CERTIFICATE-----"
    first, last = text.find(begin), text.find(end)
    if first < 0 or last < first:
        raise CertificateFormatError(f"expected a PEM certificate in {pem_file}, found none")
    der = ssl.PEM_cert_to_DER_cert(text[first:last + len(end)])
    tag, pos, _ = _element(der, 0)  # Certificate
    tag, pos, _ = _element(der, pos)  # tbsCertificate
    if tag != _SEQUENCE:
        raise CertificateFormatError(f"expected the tbsCertificate SEQUENCE, found tag {tag:#x}")
    tag, _, after = _element(der, pos)
    if tag == _VERSION_TAG:
        pos = after
    for _field in ("serialNumber", "signature", "issuer"):
        _, _, pos = _element(der, pos)
    tag, pos, _ = _element(der, pos)  # validity
    if tag != _SEQUENCE:
        raise CertificateFormatError(f"expected the validity SEQUENCE, found tag {tag:#x}")
    _, _, pos = _element(der, pos)  # notBefore
    tag, start, stop = _element(der, pos)
    return _time(tag, der[start:stop].decode("ascii", "replace"))


def expiry_warning(pem_file: Path, now: datetime.datetime | None = None,
                   within_days: int = WARN_WITHIN_DAYS) -> str | None:
    """One line if the certificate has expired or expires within ``within_days``; None if it is good for longer."""
    now = now or datetime.datetime.now(datetime.UTC)
    try:
        ends = not_after(pem_file)
    except (OSError, ValueError) as exc:
        return f"cannot tell when the TLS certificate {pem_file} expires ({exc}); check it with openssl x509 -enddate"
    stamp = ends.strftime("%Y-%m-%d %H:%M UTC")
    if ends <= now:
        return (f"the TLS certificate {pem_file} expired on {stamp}: robots will refuse the handshake; "
                "issue a new one (deploy/tls/make-certs.sh) and restart")
    left = ends - now
    if left <= datetime.timedelta(days=within_days):
        days = left.total_seconds() / 86400.0
        return (f"the TLS certificate {pem_file} expires on {stamp}, in {days:.1f} days: robots will then refuse "
                "the handshake; issue a new one (deploy/tls/make-certs.sh) before then")
    return None
