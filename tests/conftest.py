"""Settings and fixtures shared by the whole suite.

Hypothesis runs a "ci" profile under CI (more examples, no deadline: the
machine is shared and noisy, and speed is measured in benchmarks, never in
tests) and a lighter "dev" profile otherwise.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings
from shared_dirs import SHOP2_HOME
from tls_certs import OPENSSL, OPENSSL_MISSING, Pki, make_pki

# The workstation (and every child process a test starts) looks for SHOP2 at
# $SHOP2_HOME; a tree found through SHOP2_THIRD_PARTY or beside the clone is
# handed on that way, so every test agrees on which SHOP2 it uses.
if not os.environ.get("SHOP2_HOME") and (SHOP2_HOME / "shop2.asd").is_file():
    os.environ["SHOP2_HOME"] = str(SHOP2_HOME)

settings.register_profile(
    "ci",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile(
    "dev",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    """Throwaway certificates, made once per test module (:mod:`tls_certs`); without openssl its tests skip."""
    if OPENSSL is None:
        pytest.skip(OPENSSL_MISSING)
    return make_pki(tmp_path_factory.mktemp("pki"))
