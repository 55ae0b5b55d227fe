"""Configuration of the `la_sa` policy: learned latent actions with shared autonomy (Jeon, Losey and
Sadigh, "Shared Autonomy with Learned Latent Actions", RSS 2020)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_latent.policies.latent_action.configuration_latent_action import (
    LatentActionConfig,
    check_number,
)
from lerobot_latent.policies.shared_autonomy.configuration_shared_autonomy import (
    ASSISTANCE_WEIGHTS,
    SharedAutonomyConfig,
)

#: Observation key of the robot's belief over the goals: a condition of the decoder, φ(z, s, b). The
#: policy computes it (from the demonstrations in training, online at run time); no dataset records it.
OBS_BELIEF = "observation.belief"
#: How the belief's confidence, which scales α, is measured (`LaSaConfig.confidence`).
CONFIDENCES = ("max", "entropy")


@PreTrainedConfig.register_subclass("la_sa")
@dataclass
class LaSaConfig(LatentActionConfig):
    """Latent actions whose decoder also sees the robot's belief over goals, blended with assistance.

    Every field of `LatentActionConfig` applies (the encoder, the loss, the calibration, the deadband, the
    gripper button, the limits, relabeling); the guard is not available. The decoder is φ(z, s, b): the
    belief `b` (`OBS_BELIEF`) is one of `condition_keys`. The belief is `shared_autonomy`'s (its update in
    `shared_autonomy/belief.py`), fed with the motion of the controlled point: in training it is run over
    every demonstration (frame t sees the motion from t − 1 to t), at run time over the robot's observed
    motion, restarting uniform in every episode. The command is, in action units,

        a = (1 − α)·φ(z, s, b) + α·J⁺(q)·Σ_g b(g)·v_g(s),   α = weight(assistance) · confidence(b),

    with v_g the `shared_autonomy` assistive twist toward goal g (orientation held) and J⁺ the damped
    pseudo-inverse of the `end_effector` arm model; entries beyond the joints (the gripper) are φ's. Inside
    the deadband, and for non-finite inputs, the command is the zero command as for `latent_action`.

    Args:
        condition_keys: As for `latent_action`, and must hold `OBS_BELIEF` (default: the state, then it).
        assistance: The most weight the assistance gets, at full confidence: a `shared_autonomy` level,
            `no_assist` (0: φ alone), `low_assist` (1/3), `high_assist` (2/3) or `full_assist` (1).
        confidence: `max`: (max_g b(g) − 1/G) / (1 − 1/G); `entropy`: 1 − H(b) / log G. Both are 0 for
            the uniform belief and 1 for a certain one.
        entropy_weight: Weight of the goal-entropy term of the loss (our reading of the paper's entropy
            term, which we could not consult): every training row is decoded a second time with a random
            belief b̃ ~ Dirichlet(1, ..., 1) (of any entropy, often confident in a goal the demonstration
            does not head for), and must still reconstruct the demonstrated action, ‖a − φ(z, s, b̃)‖², so
            a confident belief does not remove the motion toward the other goals. 0 disables it.
        goal_key: Observation key holding the goal positions (`shared_autonomy`'s).
        goal_start: Index in `goal_key` of the first goal's first coordinate (Feed: 3).
        num_goals: Number of goals G.
        hover_offset: Added to every goal position (`None`: `shared_autonomy`'s default for `robot`).
        belief_rationality: β of the belief's Boltzmann likelihood, per second of motion at `assist_speed`.
        belief_floor: Weight of the uniform distribution mixed into the belief after every update.
        assist_gain: Proportional gain of the assistive twist toward a goal, 1/s.
        assist_speed: Speed cap of the assistive twist, and the speed that counts as full evidence in the
            belief update, m/s (`shared_autonomy`'s `linear_speed`).
        robot: Kinematic model of the arm (`end_effector`'s `robot`: `panda` or `planar`).
        fps: Control rate, Hz: the belief update's time step. Training sets it from the dataset.
    """

    condition_keys: list[str] = field(default_factory=lambda: [OBS_STATE, OBS_BELIEF])
    assistance: str = "high_assist"
    confidence: str = "max"
    entropy_weight: float = 0.1
    goal_key: str = OBS_ENV_STATE
    goal_start: int = 3
    num_goals: int = 3
    hover_offset: list[float] | None = None
    belief_rationality: float = 10.0
    belief_floor: float = 1e-3
    assist_gain: float = 2.0
    assist_speed: float = 0.1
    robot: str = "panda"
    fps: int = 20

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.is_conditional:
            raise ValueError(
                f"--policy.type=la_sa conditions the decoder on the belief: --policy.model must be cae or "
                f"cvae, got {self.model!r}."
            )
        if OBS_BELIEF not in self.condition_keys:
            raise ValueError(
                f"--policy.condition_keys must hold '{OBS_BELIEF}' (the decoder's belief), got "
                f"{self.condition_keys}."
            )
        if self.guard != "off":
            raise ValueError("--policy.type=la_sa has no guard: set --policy.guard=off.")
        if self.assistance not in ASSISTANCE_WEIGHTS:
            raise ValueError(
                f"--policy.assistance must be one of {list(ASSISTANCE_WEIGHTS)}, got {self.assistance!r}."
            )
        if self.confidence not in CONFIDENCES:
            raise ValueError(f"--policy.confidence must be one of {CONFIDENCES}, got {self.confidence!r}.")
        check_number("entropy_weight", self.entropy_weight, positive=False)
        self.assistance_config()  # refuses goal, belief and assistance settings that cannot work

    @property
    def assist_weight(self) -> float:
        """α at full confidence."""
        return ASSISTANCE_WEIGHTS[self.assistance]

    def assistance_config(self) -> SharedAutonomyConfig:
        """The `shared_autonomy` settings of the belief and the assistance (with this policy's features,
        once they are known)."""
        features = {}
        if self.input_features and OBS_STATE in self.input_features and self.output_features:
            features = {
                "input_features": {
                    key: value
                    for key, value in self.input_features.items()
                    if key in (OBS_STATE, self.goal_key)
                },
                "output_features": {ACTION: self.output_features[ACTION]},
            }
        return SharedAutonomyConfig(
            assistance=self.assistance,
            robot=self.robot,
            linear_speed=self.assist_speed,
            fps=self.fps,
            goal_key=self.goal_key,
            goal_start=self.goal_start,
            num_goals=self.num_goals,
            hover_offset=self.hover_offset,
            belief_rationality=self.belief_rationality,
            belief_floor=self.belief_floor,
            assist_target="expected",
            assist_gain=self.assist_gain,
            **features,
        )

    def validate_features(self) -> None:
        """Declare the belief (the policy supplies it), then `latent_action`'s and `shared_autonomy`'s
        checks (the joint state, the action and the goals in `goal_key`)."""
        inputs = self.input_features or {}
        inputs[OBS_BELIEF] = PolicyFeature(type=FeatureType.STATE, shape=(self.num_goals,))
        self.input_features = inputs
        super().validate_features()
        self.assistance_config().validate_features()
