"""Settings shared by the whole suite.

Hypothesis runs a "ci" profile under CI (more examples, no deadline: the
machine is shared and noisy, and speed is measured in benchmarks, never in
tests) and a lighter "dev" profile otherwise.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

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
