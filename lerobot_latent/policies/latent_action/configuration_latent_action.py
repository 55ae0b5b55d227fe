"""Configuration of the `latent_action` policy (Losey et al., "Controlling Assistive Robots with Learned
Latent Actions", ICRA 2020, §IV)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.optim.optimizers import AdamConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent.policies.latent_action.relabel import look_ahead_offsets
from lerobot_latent.policies.one_step import OneStepDeltas

#: The paper's five embeddings. `c*` models condition the decoder on the state: φ(z, s) instead of φ'(z).
MODELS = ("pca", "ae", "vae", "cae", "cvae")
#: The guard's fallbacks (`guard.py` in this folder); `off`: no guard.
GUARDS = ("off", "end_effector", "return")
#: Observation key that carries the operator's joystick input at run time.
OBS_LATENT = "observation.latent"


def check_number(name: str, value: float, positive: bool) -> None:
    """Refuse a non-finite, negative (or, if `positive`, zero) value of the field `name`."""
    kind = "positive" if positive else "non-negative"
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        raise ValueError(f"--policy.{name} must be a finite {kind} number, got {value}.")


def check_limits(action_min: list[float] | None, action_max: list[float] | None) -> None:
    """Refuse non-finite action limits, limits of different lengths, and action_min > action_max."""
    for name, bound in (("action_min", action_min), ("action_max", action_max)):
        if bound is not None and not all(math.isfinite(v) for v in bound):
            raise ValueError(f"--policy.{name} must be finite, got {bound}.")
    if action_min is not None and action_max is not None:
        if len(action_min) != len(action_max):
            raise ValueError(
                f"--policy.action_min and --policy.action_max need the same length, got "
                f"{len(action_min)} and {len(action_max)}."
            )
        above = [i for i, (low, high) in enumerate(zip(action_min, action_max, strict=True)) if low > high]
        if above:
            raise ValueError(f"--policy.action_min exceeds --policy.action_max at dimensions {above}.")


@PreTrainedConfig.register_subclass("latent_action")
@dataclass
class LatentActionConfig(OneStepDeltas, PreTrainedConfig):
    """Configuration of the latent-action autoencoder.

    An encoder ψ(s, a) embeds a demonstrated (state, action) pair into a low-dimensional latent action z;
    a decoder reconstructs the action from z alone (φ'(z): PCA, AE, VAE) or from z and the current state
    (φ(z, s): cAE, cVAE). At run time the operator's joystick *is* z, read from `latent_key`.

    The defaults are the paper's: 2-4 linear layers with tanh, Adam with lr 1e-2, and a KL weight below 1
    for the variational models to avoid posterior collapse.

    Args:
        model: Embedding, one of `pca | ae | vae | cae | cvae`. `pca` is a linear autoencoder on the
            action (under `lerobot-train` it is trained by gradient descent and converges to the PCA
            subspace; `lerobot-latent-train` fits it in closed form by SVD).
        latent_dim: Dimension d of the latent action (the joystick's axes), smaller than the action's.
        hidden_dim: Width of the hidden layers of encoder and decoder.
        num_layers: Linear layers in the encoder and in the decoder (2 to 4), with tanh between them.
        kl_weight: Weight of KL(N(μ, σ) ‖ N(0, 1)) in the loss of `vae` and `cvae`; below 1 by default.
        proportional_weight: Weight of the proportionality term added to the paper's loss, for every
            model alike: the decoder must map a scaled latent α·z (α ~ U[0, 1]) to the scaled action
            α·a (and, with `exact_zero_input=false`, z = 0 to the zero command at every training
            state), so smaller inputs move the arm proportionally slower (the paper's "scalable"). 0
            gives the paper's loss alone.
        zero_input_weight: Weight, inside the proportionality term, of its z = 0 part (the decoder
            must give the zero command at z = 0 at every training state) relative to its α·z part.
            Only with `exact_zero_input=false`: otherwise that part is zero by construction.
        exact_zero_input: Decode with f(z, s) − f(0, s) + a₀ for the decoder network f (a₀ the zero
            command), in training and on every run-time path, so that zero input gives exactly the zero
            command at every state, for every model alike. False: f itself, with z = 0 → a₀ only
            trained (the paper's decoder when `proportional_weight` is 0 too).
        calibration_quantile: Full stick deflection reaches this quantile of the demonstrated latents'
            magnitudes (per latent dimension; tracked during training and stored in the checkpoint), so
            the whole demonstrated speed range is within the stick's range, for every model.
        condition_keys: Observation keys (concatenated in this order) that the encoder always sees and
            that the decoder of `cae`/`cvae` is conditioned on.
        latent_key: Observation key of the operator's latent input at inference, shape `(latent_dim,)`.
        latent_range: Stick inputs are clipped to `[-latent_range, latent_range]`; full deflection is
            then mapped onto the calibrated latent (see `calibration_quantile`) and the alignment
            rotation, the same way by `select_action` and `LatentController`.
        deadband: Joystick deadband: a stick input with Euclidean norm below it gives a zero command, on
            both paths (`LatentController.step`, and `select_action` whose postprocessor zeroes those rows).
        gripper_action_index: The action entry the operator's gripper button drives (e.g. 7, the
            robosuite tasks' gripper button), or `None` for none (the decoder decides every entry). The
            entry holds the last pressed state (+1 after a close press, -1 after an open press, 0 before
            any; `lerobot_latent.foundations.operator_input.latch_gripper`), clipped into the action
            limits, also while the stick rests in the deadband; the same on both paths (`select_action`,
            whose state `reset()` clears, and `LatentController.step(..., gripper=state)`).
        action_min: Lowest allowed action per dimension, in action units. `None` takes the demonstrated
            minimum from the dataset statistics when the processors are built.
        action_max: Highest allowed action per dimension (`None`: the demonstrated maximum).
        relabel_copies: Noisy-state relabeling (`relabel.py` in this folder, the same in
            `lerobot-train` and `lerobot-latent-train`): noisy copies of every demonstrated state in a
            training batch, each labelled with the action that takes it back onto the demonstration.
            0 (the default): off, the paper's training on the demonstrations as recorded. The
            repeated-interaction latent-action work uses 5.
        relabel_sigma: Standard deviation of the noise added to the integrated state entries (state
            units, rad for joints). Sources: the original authors' code 0.1 rad; LILA 0.01; the
            repeated-interaction work 0.05 (this default).
        relabel_horizon: Each copy is labelled toward the demonstrated state j ∈ 1..horizon steps
            ahead (uniformly), as the velocity (s_{t+j} − s̃) / (j·dt) clipped to the action limits.
            Sources: the repeated-interaction work 5 (this default); LILA windows of 1-10.
        relabel_behind: Also label toward states j steps behind (the original authors' code uses
            states ahead and behind).
        relabel_task: The `--env.type` (e.g. `robosuite_feed`) whose declaration
            (`LatentTaskConfig.action_velocity_of`) names which action entries are velocities of which
            `observation.state` entries; needed with `relabel_copies`, refused for a task that declares
            none.
        guard: The guard (`guard.py` in this folder, docs/guard.md): `off` (the default, and what a
            checkpoint saved before the field existed loads with: the latent action alone), or the
            fallback that takes over as the robot leaves the training states, command =
            α·φ(z, s) + (1 − α)·fallback: `end_effector` (the same stick drives the `end_effector`
            policy's mode-switching teleoperation, with its mode button) or `return` (motion toward the
            nearest demonstrated state, scaled by the stick's magnitude). Both trainers fit the
            familiarity model on the training states and store it in `model.safetensors`.
        guard_states: Training states the stored familiarity model holds; set by the trainer when it
            fits the guard (0: not fitted), it sizes the checkpoint's `guard_model.states`.
        guard_max_states: At most this many training states are stored (every k-th frame beyond).
        guard_k: Nearest training states a novelty averages over (the coverage measure's `k`).
        guard_folds: Groups of episodes for the held-out calibration of the novelty's scale.
        guard_quantile: Quantile of the held-out novelties that is the out-of-data threshold thr.
        guard_ramp_start: α's ramp: α* = 1 at novelty up to `guard_ramp_start`·thr (a chosen value:
            half the out-of-data threshold) ...
        guard_ramp_end: ... α* = 0 from `guard_ramp_end`·thr on (at the threshold: beyond it the
            fallback drives), a smoothstep between.
        guard_play: Hysteresis: α moves only when α* leaves α ± play (so states hovering about one
            novelty do not make α chatter); it always settles on exactly 1 and exactly 0.
        guard_max_change: Rate limit: α changes by at most this per control step (0.1: a full hand-over
            takes 10 steps, 0.5 s at 20 Hz).
        guard_return_s: `return`: full deflection moves toward the nearest demonstrated state at the
            speed that would reach it in this many seconds.
        guard_task: `return`: the `--env.type` that declares which action entries are velocities of
            which state entries (`None`: `relabel_task`).
        guard_robot: `end_effector`: its kinematic model, `panda` or `planar` (`EndEffectorConfig.robot`).
        guard_modes: `end_effector`: its modes (`EndEffectorConfig.modes`; `None`: the robot's default),
            one twist component per latent axis.
        guard_linear_speed: `end_effector`: speed of the controlled point at full deflection, m/s.
        guard_angular_speed: `end_effector`: angular speed at full deflection, rad/s.
        task: Task the embedding was learned for, written into the Hub model card. `None`: filled from
            the training dataset's task strings.
        device: Torch device; the models are tiny MLPs, fastest on the CPU.
        push_to_hub: Push the trained checkpoint to the Hub (needs `repo_id`). Off by default, unlike
            LeRobot's other policies, because lerobot-latent's workflows run offline.
        optimizer_lr: Adam learning rate (the paper's 1e-2).
        optimizer_weight_decay: Adam weight decay.
        scheduler_warmup_steps: Linear warm-up steps of the cosine learning-rate schedule.
        scheduler_decay_steps: Length of the cosine decay (auto-scaled by LeRobot to shorter runs).
        scheduler_decay_lr: Learning rate at the end of the decay.
    """

    model: str = "cvae"
    latent_dim: int = 1
    hidden_dim: int = 30
    num_layers: int = 3
    kl_weight: float = 0.01
    proportional_weight: float = 1.0
    zero_input_weight: float = 1.0
    exact_zero_input: bool = True
    calibration_quantile: float = 1.0
    condition_keys: list[str] = field(default_factory=lambda: [OBS_STATE])
    latent_key: str = OBS_LATENT
    latent_range: float = 1.0
    deadband: float = 0.05
    gripper_action_index: int | None = None
    action_min: list[float] | None = None
    action_max: list[float] | None = None
    relabel_copies: int = 0
    relabel_sigma: float = 0.05
    relabel_horizon: int = 5
    relabel_behind: bool = False
    relabel_task: str | None = None
    guard: str = "off"
    guard_states: int = 0
    guard_max_states: int = 10_000
    guard_k: int = 5
    guard_folds: int = 5
    guard_quantile: float = 0.99
    guard_ramp_start: float = 0.5
    guard_ramp_end: float = 1.0
    guard_play: float = 0.2
    guard_max_change: float = 0.1
    guard_return_s: float = 1.0
    guard_task: str | None = None
    guard_robot: str = "panda"
    guard_modes: list[list[str]] | None = None
    guard_linear_speed: float = 0.1
    guard_angular_speed: float = 0.5
    task: str | None = None
    push_to_hub: bool = False
    device: str | None = "cpu"

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    optimizer_lr: float = 1e-2
    optimizer_weight_decay: float = 0.0
    scheduler_warmup_steps: int = 100
    scheduler_decay_steps: int = 15_000
    scheduler_decay_lr: float = 1e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model not in MODELS:
            raise ValueError(f"--policy.model must be one of {MODELS}, got '{self.model}'.")
        if not 2 <= self.num_layers <= 4:
            raise ValueError(
                f"--policy.num_layers must be 2, 3 or 4 (the paper's range), got {self.num_layers}."
            )
        if self.latent_dim < 1 or self.hidden_dim < 1:
            raise ValueError("--policy.latent_dim and --policy.hidden_dim must be positive.")
        check_number("kl_weight", self.kl_weight, positive=False)
        check_number("proportional_weight", self.proportional_weight, positive=False)
        check_number("zero_input_weight", self.zero_input_weight, positive=False)
        if not 0.5 <= self.calibration_quantile <= 1:
            raise ValueError(
                f"--policy.calibration_quantile must be in [0.5, 1], got {self.calibration_quantile}."
            )
        check_number("latent_range", self.latent_range, positive=True)
        check_number("deadband", self.deadband, positive=False)
        check_limits(self.action_min, self.action_max)
        if not self.condition_keys:
            raise ValueError("--policy.condition_keys needs at least one observation key.")
        self.check_relabeling()
        self.check_guard()

    def check_relabeling(self) -> None:
        """Refuse relabeling settings that cannot work (see the `relabel_*` fields)."""
        if self.relabel_copies < 0:
            raise ValueError(
                f"--policy.relabel_copies must be 0 (off) or positive, got {self.relabel_copies}."
            )
        if not self.relabel_copies:
            return
        check_number("relabel_sigma", self.relabel_sigma, positive=False)
        if self.relabel_horizon < 1:
            raise ValueError(f"--policy.relabel_horizon must be at least 1 step, got {self.relabel_horizon}.")
        if self.relabel_task is None:
            raise ValueError(
                "--policy.relabel_copies needs --policy.relabel_task=<env type> (e.g. robosuite_feed), the "
                "task that declares which action entries are velocities of which state entries."
            )
        if OBS_STATE not in self.condition_keys:
            raise ValueError(
                f"--policy.relabel_copies perturbs '{OBS_STATE}', which --policy.condition_keys "
                f"{self.condition_keys} does not hold; add it or set --policy.relabel_copies=0."
            )

    def check_guard(self) -> None:
        """Refuse guard settings that cannot work (see the `guard*` fields)."""
        if self.guard not in GUARDS:
            raise ValueError(f"--policy.guard must be one of {GUARDS}, got {self.guard!r}.")
        if self.guard == "off":
            return
        if list(self.condition_keys) != [OBS_STATE]:
            raise ValueError(
                f"--policy.guard measures the familiarity of '{OBS_STATE}': it needs --policy.condition_keys="
                f"['{OBS_STATE}'], got {self.condition_keys}; or set --policy.guard=off."
            )
        if self.guard_states < 0 or self.guard_max_states < 2 or self.guard_k < 1 or self.guard_folds < 2:
            raise ValueError(
                "--policy.guard_states must be >= 0, guard_max_states >= 2, guard_k >= 1 and "
                f"guard_folds >= 2, got {self.guard_states}, {self.guard_max_states}, {self.guard_k}, "
                f"{self.guard_folds}."
            )
        if not 0 < self.guard_quantile < 1:
            raise ValueError(f"--policy.guard_quantile must be in (0, 1), got {self.guard_quantile}.")
        if not (math.isfinite(self.guard_ramp_end) and 0 <= self.guard_ramp_start < self.guard_ramp_end):
            raise ValueError(
                "--policy.guard_ramp_start and guard_ramp_end need 0 <= start < end (multiples of the "
                f"out-of-data threshold), got {self.guard_ramp_start} and {self.guard_ramp_end}."
            )
        if not 0 <= self.guard_play < 0.5:
            raise ValueError(f"--policy.guard_play must be in [0, 0.5), got {self.guard_play}.")
        if not 0 < self.guard_max_change <= 1:
            raise ValueError(f"--policy.guard_max_change must be in (0, 1], got {self.guard_max_change}.")
        check_number("guard_return_s", self.guard_return_s, positive=True)
        check_number("guard_linear_speed", self.guard_linear_speed, positive=True)
        check_number("guard_angular_speed", self.guard_angular_speed, positive=True)
        if self.guard == "return" and (self.guard_task or self.relabel_task) is None:
            raise ValueError(
                "--policy.guard=return needs --policy.guard_task=<env type> (e.g. robosuite_feed), the task "
                "that declares which action entries are velocities of which state entries."
            )

    def action_velocity_of(
        self, task: str | None = None, field_name: str = "relabel_task", user: str = "relabel_copies"
    ) -> tuple[int | None, ...]:
        """The declaration of `task` (default `relabel_task`; errors name `--policy.<field_name>` and the
        option `user` that needs it) of which action entries are velocities of which state entries."""
        import lerobot_latent.tasks  # noqa: F401  (registers every --env.type of lerobot-latent)

        task = self.relabel_task if task is None else task
        known = sorted(EnvConfig.get_known_choices())
        if task not in known:
            raise ValueError(f"--policy.{field_name}={task!r} is no --env.type; known: {known}.")
        declared = EnvConfig.get_choice_class(task)()
        declared = declared.action_velocity_of() if hasattr(declared, "action_velocity_of") else None
        if declared is None:
            off = "0" if user == "relabel_copies" else "off"
            raise ValueError(
                f"--policy.{user}: task {task} declares no velocity semantics "
                f"(LatentTaskConfig.action_velocity_of); set --policy.{user}={off}."
            )
        return tuple(declared)

    @property
    def is_variational(self) -> bool:
        return self.model in ("vae", "cvae")

    @property
    def is_conditional(self) -> bool:
        return self.model in ("cae", "cvae")

    @property
    def observation_delta_indices(self) -> list[int] | None:
        """With relabeling, the frames a training batch holds around each state (LeRobot's
        `delta_timestamps`); otherwise `None` (one frame)."""
        if not self.relabel_copies:
            return None
        return look_ahead_offsets(self.relabel_horizon, self.relabel_behind)

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig:
        return CosineDecayWithWarmupSchedulerConfig(
            num_warmup_steps=self.scheduler_warmup_steps,
            num_decay_steps=self.scheduler_decay_steps,
            peak_lr=self.optimizer_lr,
            decay_lr=self.scheduler_decay_lr,
        )

    @property
    def condition_dim(self) -> int:
        return sum(self.input_features[key].shape[0] for key in self.condition_keys)

    @property
    def action_dim(self) -> int:
        return self.output_features[ACTION].shape[0]

    def validate_features(self) -> None:
        """Check the dataset provides what the model needs, and declare the operator's latent input."""
        inputs, outputs = self.input_features or {}, self.output_features or {}
        missing = [key for key in self.condition_keys if key not in inputs]
        if missing:
            raise ValueError(
                f"The latent_action policy conditions on {missing}, but the dataset has no such feature "
                f"(it has {sorted(inputs)}). Record '{OBS_STATE}' in the dataset, or choose existing keys "
                "with --policy.condition_keys."
            )
        if ACTION not in outputs:
            raise ValueError(
                f"The latent_action policy reconstructs '{ACTION}', "
                f"but the dataset has no '{ACTION}' feature."
            )
        if self.latent_dim >= self.action_dim:
            raise ValueError(
                f"--policy.latent_dim ({self.latent_dim}) must be smaller than the action dimension "
                f"({self.action_dim}): a latent action is a low-dimensional embedding."
            )
        index = self.gripper_action_index
        if index is not None and not 0 <= index < self.action_dim:
            raise ValueError(
                f"--policy.gripper_action_index must name an action entry in [0, {self.action_dim}), got "
                f"{index}; or leave it unset (None) for a decoder without a gripper button."
            )
        for name, bound in (("action_min", self.action_min), ("action_max", self.action_max)):
            if bound is not None and len(bound) != self.action_dim:
                raise ValueError(f"--policy.{name} needs {self.action_dim} values, got {len(bound)}.")
        inputs[self.latent_key] = PolicyFeature(type=FeatureType.STATE, shape=(self.latent_dim,))
        self.input_features = inputs
