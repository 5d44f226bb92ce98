"""Seeded sensor noise and wheel slip: the only randomness in the simulator.

All draws come from one ``random.Random(seed)``, so a run is reproducible from
its seed and never depends on the wall clock.  ``NoiseConfig.off()`` (the
default) makes the simulator exactly deterministic and noise-free.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

__all__ = ["NoiseConfig", "Noise"]


@dataclass(frozen=True)
class NoiseConfig:
    """Standard deviations of the simulated imperfections (0 = none)."""

    seed: int = 0
    ground_sigma: float = 0.0        # reflectance units (0..1)
    range_sigma_m: float = 0.0       # IR / ultrasonic range noise
    slip_sigma: float = 0.0          # per-step relative wheel slip
    wheel_scale_sigma: float = 0.0   # per-run relative wheel diameter error (calibration)

    @classmethod
    def off(cls) -> NoiseConfig:
        return cls()

    @classmethod
    def typical(cls, seed: int) -> NoiseConfig:
        """Noise levels of a worn lab robot: a few percent on every channel."""
        return cls(seed=seed, ground_sigma=0.03, range_sigma_m=0.003, slip_sigma=0.03, wheel_scale_sigma=0.01)


class Noise:
    """Draws noise as configured; a zero sigma draws nothing (keeps the stream stable)."""

    def __init__(self, config: NoiseConfig) -> None:
        self.config = config
        self._rng = random.Random(config.seed)
        s = config.wheel_scale_sigma
        self.wheel_scale = (1.0 + self._rng.gauss(0.0, s), 1.0 + self._rng.gauss(0.0, s)) if s else (1.0, 1.0)

    def ground(self, value: float) -> float:
        s = self.config.ground_sigma
        v = value + self._rng.gauss(0.0, s) if s else value
        return min(1.0, max(0.0, v))

    def range(self, value_m: float, lo: float, hi: float) -> float:
        s = self.config.range_sigma_m
        v = value_m + self._rng.gauss(0.0, s) if s else value_m
        return min(hi, max(lo, v))

    def slip(self) -> float:
        """Fraction of a wheel's surface speed that reaches the floor this step."""
        s = self.config.slip_sigma
        return 1.0 - abs(self._rng.gauss(0.0, s)) if s else 1.0
