"""Counters and latency percentiles for ``QUERY STATUS`` and the benchmark."""

from __future__ import annotations

import collections
import time
from dataclasses import dataclass, field

__all__ = ["Stats", "percentile"]


def percentile(sorted_values: list[float], fraction: float) -> float:
    """The nearest-rank percentile of already sorted values (0.0 when empty)."""
    if not sorted_values:
        return 0.0
    rank = max(0, min(len(sorted_values) - 1, int(round(fraction * len(sorted_values) + 0.5)) - 1))
    return sorted_values[rank]


@dataclass
class Stats:
    """What the server has done since it started. Latencies keep the last 10,000 plans."""

    started_at: float = field(default_factory=time.monotonic)
    served: int = 0
    failures: int = 0
    in_flight: int = 0
    connections: int = 0
    repeats: int = 0
    latencies_ms: collections.deque[float] = field(default_factory=lambda: collections.deque(maxlen=10_000))
    failure_reasons: collections.Counter[str] = field(default_factory=collections.Counter)

    @property
    def uptime_s(self) -> float:
        return time.monotonic() - self.started_at

    def record(self, elapsed_ms: float, failure_code: str | None) -> None:
        self.served += 1
        if failure_code is None:
            self.latencies_ms.append(elapsed_ms)
        else:
            self.failures += 1
            self.failure_reasons[failure_code] += 1

    def record_repeat(self) -> None:
        """A reply sent again for a request seen before (no planning, so no latency recorded)."""
        self.served += 1
        self.repeats += 1

    def latency_percentiles(self) -> dict[str, float]:
        values = sorted(self.latencies_ms)
        return {name: round(percentile(values, q), 3) for name, q in (("p50", 0.5), ("p90", 0.9), ("p99", 0.99))}
