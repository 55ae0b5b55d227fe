"""The demonstrators' speed: an episode's mean with a slow oscillation, as a person's motion varies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SpeedProfile:
    """`mean · (1 + variation · sin(2π t / period + phase))`.

    Args:
        mean: The episode's mean speed.
        variation: Relative amplitude of the oscillation.
        period: Period of the oscillation, s.
        phase: Phase of the oscillation, rad.
    """

    mean: float
    variation: float
    period: float
    phase: float

    @classmethod
    def sample(
        cls, rng: np.random.Generator, speed_range: tuple[float, float], variation: float
    ) -> SpeedProfile:
        """A random mean in `speed_range`, phase and period (4–10 s)."""
        mean = float(rng.uniform(*speed_range))
        phase = float(rng.uniform(0, 2 * np.pi))
        period = float(rng.uniform(4.0, 10.0))
        return cls(mean=mean, variation=variation, period=period, phase=phase)

    def at(self, t: float) -> float:
        """The speed at time `t` of the episode."""
        return self.mean * (1 + self.variation * np.sin(2 * np.pi * t / self.period + self.phase))
