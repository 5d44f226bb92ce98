"""Which :class:`~robot.lpl.policy.DomainPolicy` each planning domain uses.

A domain's rules live in its binding file (:mod:`robot.lpl.bindings`):
every domain with a file shipped in ``robot/lpl/bindings`` has a policy
here, built from that file, and a robot given its own file
(``--bindings``) gets one built from it.  The forklift's keeps its own
class name, :class:`~robot.lpl.forklift_policy.ForkliftPolicy`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from .binding_policy import BindingPolicy
from .bindings import Bindings, bundled_bindings, bundled_domains
from .forklift_policy import ForkliftPolicy
from .policy import DomainPolicy

__all__ = ["DOMAIN_POLICIES", "policy_for"]


def _shipped() -> dict[str, Callable[[], DomainPolicy]]:
    table: dict[str, Callable[[], DomainPolicy]] = {
        name.upper(): partial(BindingPolicy, bundled_bindings(name)) for name in bundled_domains()
    }
    table["FORKLIFT"] = ForkliftPolicy
    return table


#: Domain name (upper case) -> a factory of its policy.
DOMAIN_POLICIES: dict[str, Callable[[], DomainPolicy]] = _shipped()


def policy_for(domain: str, bindings: Bindings | None = None) -> DomainPolicy:
    """The policy of ``domain`` (any case): from ``bindings`` when given, else the shipped file's.

    UnknownDomainError when neither exists.
    """
    if bindings is not None:
        return BindingPolicy(bindings)
    factory = DOMAIN_POLICIES.get(domain.upper())
    if factory is None:
        bundled_bindings(domain)  # raises UnknownDomainError, listing the domains it knows
    assert factory is not None
    return factory()
