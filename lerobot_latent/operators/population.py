"""A population of simulated participants: each one's parameters, sampled from documented ranges.

The ranges and where they come from are in docs/operators.md. A range whose two ends are equal fixes
the parameter (e.g. `beta=[5, 5]` for one point of a β sensitivity run).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

#: Mixed into every participant's seed, so that participant `seed` does not share random numbers with
#: an env or a policy seeded with the same integer.
_POPULATION_KEY = 0x5EED0


@dataclass(frozen=True)
class OperatorParams:
    """One simulated participant.

    Attributes:
        beta: Rationality β of the Boltzmann choice over candidate inputs (scores are scale-free,
            see `RationalOperator`); higher is more deliberate, 0 is uniformly random, `inf` is greedy
            (always the best-scoring input).
        reaction_time_s: Visuomotor delay: the person acts on what they saw this long ago.
        noise: Signal-dependent input noise: the stick lands at `u + noise·‖u‖·ε`, `ε ~ N(0, I)`.
        memory_s: Time constant of what the person remembers of the interface (the learner's
            forgetting `λ = exp(-step_s / memory_s)`).
        done_threshold: The person presses done when within `done_threshold · tolerance` of the
            final target.
    """

    beta: float
    reaction_time_s: float
    noise: float
    memory_s: float
    done_threshold: float

    def noise_free(self) -> OperatorParams:
        """The same participant without any noise: greedy choice (β = ∞, the best-scoring input), no
        reaction delay, no stick noise; memory and done threshold unchanged."""
        return dataclasses.replace(self, beta=math.inf, reaction_time_s=0.0, noise=0.0)

    def delay_steps(self, step_s: float) -> int:
        """The reaction time in env steps of `step_s` seconds."""
        return int(round(self.reaction_time_s / step_s))

    def forgetting(self, step_s: float) -> float:
        """The learner's forgetting factor per env step of `step_s` seconds."""
        return math.exp(-step_s / self.memory_s)


@dataclass
class PopulationRanges:
    """Ranges from which each participant's `OperatorParams` are drawn (β log-uniform, the others
    uniform); every range is `[low, high]`, equal ends fix the value.

    Attributes:
        beta: Rationality β (log-uniform).
        reaction_time_s: Reaction delay in seconds.
        noise: Signal-dependent input noise (fraction of the deflection).
        memory_s: Memory time constant of the interface learner, in seconds.
        done_threshold: Fraction of the task's tolerance within which the person presses done.
    """

    beta: tuple[float, float] = (3.0, 30.0)
    reaction_time_s: tuple[float, float] = (0.2, 0.3)
    noise: tuple[float, float] = (0.05, 0.15)
    memory_s: tuple[float, float] = (1.0, 4.0)
    done_threshold: tuple[float, float] = (0.5, 0.9)

    def __post_init__(self) -> None:
        for name, (low, high), minimum in (
            ("beta", self.beta, 0.0),
            ("reaction_time_s", self.reaction_time_s, 0.0),
            ("noise", self.noise, 0.0),
            ("memory_s", self.memory_s, 1e-9),
            ("done_threshold", self.done_threshold, 1e-9),
        ):
            if not (math.isfinite(low) and math.isfinite(high) and minimum <= low <= high):
                raise ValueError(
                    f"{name}=[{low}, {high}] is not a valid range: use two finite numbers, "
                    f"low <= high, low >= {minimum}"
                )
        if self.beta[0] == 0.0 and self.beta[1] > 0.0:
            raise ValueError("beta is sampled log-uniformly: its range must not start at 0 (or use [0, 0])")

    def sample(self, seed: int) -> OperatorParams:
        """The parameters of participant `seed` (the same seed gives the same participant)."""
        rng = np.random.default_rng([int(seed), _POPULATION_KEY])
        low, high = self.beta
        beta = low if low == high else float(np.exp(rng.uniform(np.log(low), np.log(high))))
        return OperatorParams(
            beta=beta,
            reaction_time_s=float(rng.uniform(*self.reaction_time_s)),
            noise=float(rng.uniform(*self.noise)),
            memory_s=float(rng.uniform(*self.memory_s)),
            done_threshold=float(rng.uniform(*self.done_threshold)),
        )
