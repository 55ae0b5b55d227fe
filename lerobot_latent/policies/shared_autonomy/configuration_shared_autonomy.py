"""Configuration of the `shared_autonomy` policy: policy blending over discrete goals (Dragan & Srinivasa
2013; Javdani et al. 2018), the HARMONIC baselines of Losey et al. (ICRA 2020, §VI-A)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig
from lerobot.utils.constants import OBS_ENV_STATE

from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.policies.shared_autonomy.belief import ASSIST_TARGETS

#: Weight α of the assistive twist in the command `(1 - α) · human + α · assistive`. The paper: "High
#: Assist ... the assistive action was given twice the weight of the human's input" (α = 2/3); Low Assist is
#: its mirror, the human's input twice the assistive action's weight (α = 1/3, our reading: the paper gives
#: no number); No Assist is the human's twist, Full Assist the assistive twist alone.
ASSISTANCE_WEIGHTS = {"no_assist": 0.0, "low_assist": 1.0 / 3.0, "high_assist": 2.0 / 3.0, "full_assist": 1.0}
#: Feed's morsels are cubes of half-size 0.011 m; the fork succeeds 0-0.05 m above a morsel's top, and the
#: demonstrations hover 0.012-0.035 m above it. The default hover point: 0.035 m above the centre.
FEED_HOVER_OFFSET = [0.0, 0.0, 0.035]


@PreTrainedConfig.register_subclass("shared_autonomy")
@dataclass
class SharedAutonomyConfig(EndEffectorConfig):
    """Shared autonomy by policy blending, on top of the `end_effector` interface.

    The operator's stick goes through the same mode-switching twist mapping as `end_effector` (every field
    of `EndEffectorConfig` applies). The robot keeps a belief over the task's discrete goals, read from the
    observation, updated every step from the operator's commanded twist (`belief` in this folder:
    a Boltzmann likelihood of the input's direction towards each goal), and commands
    `(1 - α) · human twist + α · assistive twist`, with `α` from `assistance` (`ASSISTANCE_WEIGHTS`). The
    assistive twist moves the controlled point towards the goal (orientation held). The belief restarts
    uniform in every episode (`reset()`). During a mode switch's dwell the arm holds still.

    Args:
        assistance: `no_assist` (α = 0), `low_assist` (1/3), `high_assist` (2/3: the assistive action
            has twice the human's weight, as in the paper) or `full_assist` (1).
        goal_key: Observation key holding the goal positions.
        goal_start: Index in `goal_key` of the first goal's first coordinate. Feed's `environment_state` is
            the fork tip's xyz, then the three morsel centres' xyz: goals start at 3.
        num_goals: Number of goals, stored one after another (each with the robot's linear dimension:
            3 for `panda`, 2 for `planar`).
        hover_offset: Added to every goal position: the point the controlled point should reach, m.
            `None`: `panda`: above Feed's morsel (`FEED_HOVER_OFFSET`); `planar`: the goal itself.
        belief_rationality: β of the Boltzmann likelihood, per second of full-deflection input (10: one
            second of full deflection pointed straight at one goal and 90° away from another makes the first
            e^10 times more likely than the second).
        belief_floor: Weight of the uniform distribution mixed into the belief after every update.
        assist_target: `expected` (the belief-weighted assistive action, a first-order hindsight
            optimization as in Javdani et al.) or `argmax` (towards the most likely goal, Dragan & Srinivasa).
        assist_gain: Proportional gain of the assistive action towards its goal, 1/s; its speed is capped at
            `linear_speed`, the operator's full-deflection speed.
    """

    assistance: str = "high_assist"
    goal_key: str = OBS_ENV_STATE
    goal_start: int = 3
    num_goals: int = 3
    hover_offset: list[float] | None = None
    belief_rationality: float = 10.0
    belief_floor: float = 1e-3
    assist_target: str = "expected"
    assist_gain: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.assistance not in ASSISTANCE_WEIGHTS:
            raise ValueError(
                f"--policy.assistance must be one of {list(ASSISTANCE_WEIGHTS)}, got {self.assistance!r}."
            )
        if self.assist_target not in ASSIST_TARGETS:
            raise ValueError(
                f"--policy.assist_target must be one of {ASSIST_TARGETS}, got {self.assist_target!r}."
            )
        if self.num_goals < 1 or self.goal_start < 0:
            raise ValueError("--policy.num_goals must be positive and --policy.goal_start non-negative.")
        if len(self.hover) != self.linear_dim:
            raise ValueError(
                f"--policy.hover_offset needs {self.linear_dim} values for --policy.robot={self.robot}, "
                f"got {self.hover_offset}."
            )
        if self.belief_rationality < 0 or not 0 <= self.belief_floor < 1 or not self.assist_gain > 0:
            raise ValueError(
                "--policy.belief_rationality must be >= 0, --policy.belief_floor in [0, 1) and "
                "--policy.assist_gain positive."
            )

    @property
    def hover(self) -> list[float]:
        """`hover_offset`, or the robot's default."""
        if self.hover_offset is not None:
            return list(self.hover_offset)
        return list(FEED_HOVER_OFFSET) if self.robot == "panda" else [0.0] * self.linear_dim

    @property
    def assist_weight(self) -> float:
        return ASSISTANCE_WEIGHTS[self.assistance]

    def validate_features(self) -> None:
        super().validate_features()
        feature = self.input_features.get(self.goal_key)
        needed = self.goal_start + self.num_goals * self.linear_dim
        if feature is None or feature.shape[0] < needed:
            raise ValueError(
                f"The shared_autonomy policy reads {self.num_goals} goals of {self.linear_dim} coordinates "
                f"from '{self.goal_key}' starting at index {self.goal_start} ({needed} entries), but the "
                f"features give {None if feature is None else feature.shape}; use an env with goals in its "
                "environment_state (e.g. --env.type=robosuite_feed) or set --policy.goal_key/goal_start."
            )
