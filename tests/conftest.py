"""Settings shared by the whole suite.

Hypothesis runs a "ci" profile under CI (more examples, no deadline: the
machine is shared and noisy, and speed is measured in benchmarks, never in
tests) and a lighter "dev" profile otherwise.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings
from shared_dirs import SHOP2_HOME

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
