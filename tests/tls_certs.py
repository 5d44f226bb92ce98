"""Throwaway certificates for the TLS tests, made with the system ``openssl`` in a temporary folder.

No key is ever committed: each test session makes a CA, a server
certificate for ``localhost`` and ``127.0.0.1``, client certificates
signed by the CA for robot1 and robot2 (each naming its robot: CN and, for
robot2, a DNS subjectAltName too), and a second CA (with its own server and
client certificates) that nobody trusts.  Tests that need them skip, saying why,
when ``openssl`` is missing.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

__all__ = ["Pki", "make_pki", "needs_openssl", "OPENSSL", "OPENSSL_MISSING"]

OPENSSL = shutil.which("openssl")
OPENSSL_MISSING = "the TLS tests make their certificates with openssl, which is not on PATH (apt-get install openssl)"
needs_openssl = pytest.mark.skipif(OPENSSL is None, reason=OPENSSL_MISSING)

_KEY = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]


@dataclass(frozen=True)
class Pki:
    """The files of one test PKI (all PEM)."""

    ca: Path
    server_cert: Path
    server_key: Path
    client_cert: Path
    client_key: Path
    #: A CA nobody trusts, and a server and a client certificate it signed.
    rogue_ca: Path
    rogue_server_cert: Path
    rogue_server_key: Path
    rogue_client_cert: Path
    rogue_client_key: Path
    #: robot2's own certificate from the trusted CA (CN and DNS subjectAltName robot2).
    robot2_cert: Path
    robot2_key: Path


def _run(*args: str) -> None:
    assert OPENSSL is not None
    subprocess.run([OPENSSL, *args], check=True, capture_output=True, timeout=60)


def _ca(folder: Path, name: str) -> tuple[Path, Path]:
    cert, key = folder / f"{name}.pem", folder / f"{name}.key"
    _run("req", "-x509", *_KEY, "-keyout", str(key), "-out", str(cert), "-days", "2", "-subj", f"/CN={name}",
         "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign,cRLSign",
         "-addext", "subjectKeyIdentifier=hash")
    return cert, key


def _leaf(folder: Path, name: str, ca: tuple[Path, Path], usage: str,
          san: str = "DNS:localhost,IP:127.0.0.1") -> tuple[Path, Path]:
    cert, key, csr, ext = (folder / f"{name}.pem", folder / f"{name}.key", folder / f"{name}.csr",
                           folder / f"{name}.ext")
    ext.write_text("basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\n"
                   f"extendedKeyUsage={usage}\nsubjectAltName={san}\n"
                   "subjectKeyIdentifier=hash\nauthorityKeyIdentifier=keyid\n", encoding="utf-8")
    _run("req", *_KEY, "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={name}")
    _run("x509", "-req", "-in", str(csr), "-CA", str(ca[0]), "-CAkey", str(ca[1]), "-CAcreateserial",
         "-out", str(cert), "-days", "2", "-extfile", str(ext))
    return cert, key


def make_pki(folder: Path) -> Pki:
    """Make every certificate and key under ``folder`` (a test's temporary directory)."""
    folder.mkdir(parents=True, exist_ok=True)
    ca, rogue = _ca(folder, "test-ca"), _ca(folder, "rogue-ca")
    # A robot's certificate serves both ways: towards the workstation, and on its own --listen port.
    server, client = _leaf(folder, "server", ca, "serverAuth"), _leaf(folder, "robot1", ca, "serverAuth,clientAuth")
    rogue_server = _leaf(folder, "rogue-server", rogue, "serverAuth")
    rogue_client = _leaf(folder, "rogue-robot", rogue, "clientAuth")
    robot2 = _leaf(folder, "robot2", ca, "serverAuth,clientAuth", "DNS:robot2,IP:127.0.0.1")
    return Pki(ca[0], *server, *client, rogue[0], *rogue_server, *rogue_client, *robot2)
