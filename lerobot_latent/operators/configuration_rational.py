"""Configuration of the noisy-rational operator (`--env.operator.type=rational`, the default) and of
its expert control (`--env.operator.type=expert`); the operator itself is `rational.RationalOperator`.

Kept in its own small module, as LeRobot keeps its configurations: draccus reads every field's
documentation from this file's source whenever a CLI builds its parser.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

from lerobot_latent.foundations.operator_contract import OperatorConfig
from lerobot_latent.operators.population import OperatorParams, PopulationRanges
from lerobot_latent.operators.rational import LEARNERS, RationalOperator


@OperatorConfig.register_subclass("rational")
@dataclass
class RationalOperatorConfig(PopulationRanges, OperatorConfig):
    """A noisy-rational operator that learns the interface (`--env.operator.type=rational`).

    Each participant (`make(..., seed)`) draws β, reaction time, input noise, memory and done threshold
    from the `PopulationRanges` fields (`beta`, `reaction_time_s`, `noise`, `memory_s`,
    `done_threshold`; docs/operators.md gives their sources). The other fields are the same for all.

    Attributes:
        directions: Stick directions of a 2-axis stick's candidate grid (1-axis: ±; more: the
            normalized points of {-1, 0, 1}^axes).
        magnitudes: Stick deflections of the candidate grid, in (0, 1].
        done_confirm_s: Once the person believes the final target reached, they rest the stick and press
            done after seeing the point stay within the threshold this long (plus their reaction time).
        switch_time_s: The time one mode switch takes the person: press, release, and a wait with the
            stick at rest (re-grip, the mode indicator); at least two steps (press, release).
        planning_horizon_s: The horizon over which the person weighs a switch's cost: a switch's value
            is the best progress in the next mode minus `switch_time_s / planning_horizon_s` per press.
        prior_variance: The interface learner's initial covariance (large = no prior knowledge).
        learner: What the person learns of the interface, per mode: `positional` (the default), a
            linear map from stick input to the watched point's motion that is affine in the watched
            position, for an effect that changes across the workspace (`PositionalRLSInterfaceModel`);
            `linear`, one such map everywhere (`RLSInterfaceModel`, the default before).
            docs/operators.md gives the validation of each.
        fixed_beta: Every participant's β in place of their draw (`inf`: greedy choice), their other
            parameters drawn as without it, so that runs at several values meet the same participants
            (`lerobot-latent-study --betas=...`). `beta=[b, b]` also fixes β, but then the other
            parameters come from another random stream (other participants). `None`: the draw.
        noise_free: The deterministic operator: every participant with greedy choice (β = ∞), no
            reaction delay and no stick noise (`OperatorParams.noise_free`); memory and done threshold
            stay the participant's draw. With `--operator.type=expert`, it separates the interface from
            the person: what remains is what the interface can do.
    """

    directions: int = 16
    magnitudes: tuple[float, ...] = (0.25, 0.5, 1.0)
    done_confirm_s: float = 0.2
    switch_time_s: float = 0.5
    planning_horizon_s: float = 2.0
    prior_variance: float = 100.0
    learner: str = "positional"
    fixed_beta: float | None = None
    noise_free: bool = False
    #: Whether the operator reads the exact effect (`ExpertOperatorConfig`) instead of learning it.
    expert: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.directions < 2:
            raise ValueError(f"directions must be >= 2, got {self.directions}")
        if not self.magnitudes or not all(0.0 < m <= 1.0 for m in self.magnitudes):
            raise ValueError(f"magnitudes must be deflections in (0, 1], got {self.magnitudes}")
        for name in ("done_confirm_s", "switch_time_s", "planning_horizon_s", "prior_variance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if self.planning_horizon_s <= 0.0 or self.prior_variance <= 0.0:
            raise ValueError("planning_horizon_s and prior_variance must be > 0")
        if self.learner not in LEARNERS:
            raise ValueError(
                f"--env.operator.learner={self.learner} is not a learner: use one of {', '.join(LEARNERS)}"
            )
        if self.fixed_beta is not None and not self.fixed_beta >= 0.0:
            raise ValueError(f"fixed_beta must be >= 0 (inf: greedy) or None, got {self.fixed_beta}")
        if self.noise_free and self.fixed_beta is not None:
            raise ValueError("noise_free fixes β = inf: drop fixed_beta (or noise_free)")

    def participant(self, seed: int) -> OperatorParams:
        """The parameters of participant `seed`: the population's draw, with `fixed_beta` and
        `noise_free` applied."""
        params = self.sample(seed)
        if self.fixed_beta is not None:
            params = dataclasses.replace(params, beta=float(self.fixed_beta))
        return params.noise_free() if self.noise_free else params

    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> RationalOperator:
        if step_s is None:
            raise ValueError(
                f"--env.operator.type={self.type} models a reaction time: make(...) needs step_s, the env's "
                "step period in seconds (1 / fps)"
            )
        if seed < 0:
            raise ValueError(f"seed (the participant) must be >= 0, got {seed}")
        return RationalOperator(self, self.participant(seed), axes, num_modes, step_s, expert=self.expert)


@OperatorConfig.register_subclass("expert")
@dataclass
class ExpertOperatorConfig(RationalOperatorConfig):
    """The control: the same person (same population), who knows the interface's one-step effect
    exactly (`OperatorView.effect`) instead of learning it (`--env.operator.type=expert`).

    The env wrapper computes the effect with its own copy of the interface (`oracle.InterfaceOracle`).

    Attributes:
        interface: The checkpoint of the interface being driven, the `pretrained_model` folder also given
            as `--policy.path` (`--env.operator.interface=...`; `lerobot-latent-study` sets it per
            condition).
    """

    interface: str | None = None
    expert: ClassVar[bool] = True
