"""Reconnect delays: exponential, capped, with seeded jitter.

A robot that loses the workstation must not hammer it when it comes back
(several robots would retry in lock step); jitter spreads them out, and a
seed keeps tests repeatable.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass

__all__ = ["Backoff"]


@dataclass(frozen=True)
class Backoff:
    """Delays ``initial_s * factor**n``, at most ``max_s``, each scaled by 1 +- ``jitter``."""

    initial_s: float = 0.05
    factor: float = 2.0
    max_s: float = 2.0
    jitter: float = 0.2
    seed: int = 0

    def delays(self) -> Iterator[float]:
        """An endless series of delays in seconds."""
        rng = random.Random(self.seed)
        delay = self.initial_s
        while True:
            spread = 1.0 + self.jitter * (2.0 * rng.random() - 1.0)
            yield min(self.max_s, delay) * spread
            delay = min(self.max_s, delay * self.factor)
