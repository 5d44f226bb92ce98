"""The forklift domain's policy: the generic one, read from ``bindings/forklift.bindings``.

Kept as a name of its own because the forklift is the paper's domain and
the default; everything it knows is in its binding file.
"""

from __future__ import annotations

from .binding_policy import BindingPolicy
from .bindings import bundled_bindings

__all__ = ["ForkliftPolicy"]


class ForkliftPolicy(BindingPolicy):
    """:class:`BindingPolicy` over the shipped forklift bindings."""

    def __init__(self) -> None:
        super().__init__(bundled_bindings("forklift"))
