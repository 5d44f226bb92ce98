"""Which :class:`~robot.lpl.policy.DomainPolicy` each planning domain uses.

One table, keyed by the domain's name as the LPL spells it (upper case).
Only the forklift domain has a policy today; a domain described by a
binding file would be one more entry here, built from that file.
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import UnknownDomainError
from .forklift_policy import ForkliftPolicy
from .policy import DomainPolicy

__all__ = ["DOMAIN_POLICIES", "policy_for"]

#: Domain name (upper case) -> a factory of its policy.
DOMAIN_POLICIES: dict[str, Callable[[], DomainPolicy]] = {
    "FORKLIFT": ForkliftPolicy,
}


def policy_for(domain: str) -> DomainPolicy:
    """The policy of ``domain`` (any case); UnknownDomainError when it has none."""
    factory = DOMAIN_POLICIES.get(domain.upper())
    if factory is None:
        raise UnknownDomainError(
            f"expected a domain with a re-planning policy among {sorted(d.lower() for d in DOMAIN_POLICIES)}, "
            f"found {domain.lower()!r}"
        )
    return factory()
