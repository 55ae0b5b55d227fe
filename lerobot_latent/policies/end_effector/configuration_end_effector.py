"""Configuration of the `end_effector` policy: mode-switching end-effector teleoperation, the baseline of
Losey et al. (ICRA 2020, §VI) and what today's assistive arms use (Herlant et al. 2016)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.optim.optimizers import AdamConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent.foundations.operator_input import BUTTONS, OBS_BUTTONS, OBS_LATENT
from lerobot_latent.policies.one_step import OneStepDeltas

ROBOTS = ("panda", "planar")
#: HARMONIC's eating study (Newman et al. 2018): a Kinova Mico driven by one 2-axis stick in three modes.
HARMONIC_MODES = [["x", "y"], ["z", "yaw"], ["pitch", "roll"]]
#: The paper's cooking study: two 2-axis sticks, a button toggles linear and angular motion.
COOKING_MODES = [["x", "y", "z", ""], ["roll", "pitch", "yaw", ""]]
#: A planar arm on one 2-axis stick: the end effector's position, then the last link's angle.
PLANAR_MODES = [["x", "y"], ["theta", ""]]
#: robosuite's table-mounted Panda base in our assistive tasks (world frame, m).
ROBOSUITE_PANDA_BASE = [-0.56, 0.0, 0.912]
#: Feed's fork tip in the grip-site frame: the fork (`robosuite_tasks.models.ForkObject`) is held along
#: the eef's z axis, its tines 0.13 m from the grip site.
FEED_FORK_TIP = [0.0, 0.0, 0.13]


@PreTrainedConfig.register_subclass("end_effector")
@dataclass
class EndEffectorConfig(OneStepDeltas, PreTrainedConfig):
    """End-effector teleoperation with mode switching.

    The operator's stick (`observation.latent`, axes in [-1, 1]) drives a Cartesian twist of the arm's
    controlled point, a few components at a time: the current mode maps each stick axis onto one twist
    component. The mode button (`observation.buttons[1]`, rising edge) cycles the modes; after a switch the
    arm holds still for `switch_dwell_s`. The twist becomes joint velocities through a damped pseudo-inverse
    of the Jacobian of the policy's own kinematic model (`arm_models` in this folder). Components that the
    current mode does not drive are held at zero velocity (e.g. the orientation while translating).
    For 8-dimensional robosuite actions the last entry is the gripper: it holds the gripper button's last
    press (+1 after close, -1 after open, 0 before any press; `latch_gripper`), as `latent_action`'s
    `gripper_action_index` does, so one press closes (or opens) the gripper fully.

    Args:
        robot: Kinematic model, `panda` (robosuite's Panda; twist `x, y, z, roll, pitch, yaw` in the world
            frame) or `planar` (the planar tasks' arm; twist `x, y, theta`).
        modes: For every mode, the twist component each stick axis drives; `"-x"` reverses an axis, `""`
            leaves it unused. The number of entries per mode is the stick's number of axes. `None`: the
            robot's default; `panda`: the HARMONIC eating study's three modes of one 2-axis stick, (x, y),
            (z, yaw), (pitch, roll) (Newman et al. 2018, the Kinova 2-axis scheme, `HARMONIC_MODES`);
            `planar`: (x, y), (theta, —) (`PLANAR_MODES`). For the cooking study's two 2-axis sticks with a
            linear/angular toggle: `[["x","y","z",""],["roll","pitch","yaw",""]]` (`COOKING_MODES`).
        linear_speed: Speed of the controlled point at full deflection, m/s. Default 0.1 m/s, between the
            mean and the peak speeds of Feed's demonstrations (measured on 6 episodes: the fork tip travels
            0.09-0.18 m in 1.8-3 s, mean 0.03-0.07 m/s, peaks 0.05-0.17 m/s). Planar arms (link lengths per
            s): e.g. 0.4, within the planar demonstrations' 0.2-0.6.
        angular_speed: Angular speed at full deflection, rad/s. Default 0.5 rad/s, below the Pour
            demonstrations' brisk tilting (0.5-0.8 rad/s).
        switch_dwell_s: Time the arm holds still after a mode switch, s. Default 0.5 s: a press plus the
            re-orientation to the new mapping (Herlant et al. 2016 measured mode switching to take a large
            share of assistive-arm task time); a chosen value, not a measured one.
        fps: Control rate the policy runs at (the env's), Hz: converts `switch_dwell_s` into steps.
        damping: Damping λ of the pseudo-inverse `J^T (J J^T + λ² I)^-1`.
        max_joint_velocity: Joint-velocity limit, rad/s: commands are scaled down uniformly to respect it,
            then clipped by the postprocessor.
        tool_offset: `panda`: the controlled point's offset from the gripper's grip site, in the grip
            site's frame, m. Default: Feed's fork tip (`FEED_FORK_TIP`), the point a person watches; `[0, 0,
            0]` controls the bare gripper.
        base_position: World position of the robot's base, for the controlled point's world position.
            `None`: the robot's default (`panda`: robosuite's table mount in our tasks,
            `ROBOSUITE_PANDA_BASE`; `planar`: `[0, 0]`).
        link_length: `planar`: the length of each link.
        state_key: Observation key of the joint positions (robosuite: 7 joints then the gripper opening).
        latent_key: Observation key of the stick axes.
        buttons_key: Observation key of the buttons `(gripper, mode, done)`.
        device: Torch device (the computation is a handful of small numpy solves).
        push_to_hub: Push the checkpoint to the Hub (off: lerobot-latent works offline).
    """

    robot: str = "panda"
    modes: list[list[str]] | None = None
    linear_speed: float = 0.1
    angular_speed: float = 0.5
    switch_dwell_s: float = 0.5
    fps: int = 20
    damping: float = 0.02
    max_joint_velocity: float = 1.0
    tool_offset: list[float] = field(default_factory=lambda: list(FEED_FORK_TIP))
    base_position: list[float] | None = None
    link_length: float = 1.0
    state_key: str = OBS_STATE
    latent_key: str = OBS_LATENT
    buttons_key: str = OBS_BUTTONS
    device: str | None = "cpu"
    push_to_hub: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.robot not in ROBOTS:
            raise ValueError(f"--policy.robot must be one of {ROBOTS}, got {self.robot!r}.")
        if self.modes is None:
            self.modes = [list(mode) for mode in (HARMONIC_MODES if self.robot == "panda" else PLANAR_MODES)]
        for name in ("linear_speed", "angular_speed", "max_joint_velocity", "fps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--policy.{name} must be positive, got {getattr(self, name)}.")
        if self.switch_dwell_s < 0 or self.damping < 0:
            raise ValueError("--policy.switch_dwell_s and --policy.damping must be non-negative.")
        if self.robot == "panda" and len(self.tool_offset) != 3:
            raise ValueError(f"--policy.tool_offset needs 3 values (m), got {self.tool_offset}.")
        if len(self.base) != self.linear_dim:
            raise ValueError(
                f"--policy.base_position needs {self.linear_dim} values for --policy.robot={self.robot}, "
                f"got {self.base_position}."
            )

    @property
    def linear_dim(self) -> int:
        """Linear twist components (and coordinates of a position): 3 for `panda`, 2 for `planar`."""
        return 3 if self.robot == "panda" else 2

    @property
    def base(self) -> list[float]:
        """`base_position`, or the robot's default."""
        if self.base_position is not None:
            return list(self.base_position)
        return list(ROBOSUITE_PANDA_BASE) if self.robot == "panda" else [0.0, 0.0]

    @property
    def axes(self) -> int:
        """Number of stick axes (entries per mode)."""
        return len(self.modes[0]) if self.modes else 0

    @property
    def dwell_steps(self) -> int:
        return round(self.switch_dwell_s * self.fps)

    def get_optimizer_preset(self) -> AdamConfig:
        """Required by LeRobot's config interface; the interface has nothing to train."""
        return AdamConfig()

    def get_scheduler_preset(self) -> None:
        return None

    @property
    def action_dim(self) -> int:
        return self.output_features[ACTION].shape[0]

    @property
    def n_joints(self) -> int:
        """Arm joints: robosuite's Panda has 7; a planar arm one per state entry."""
        return 7 if self.robot == "panda" else self.input_features[self.state_key].shape[0]

    @property
    def has_gripper(self) -> bool:
        return self.action_dim == self.n_joints + 1

    def validate_features(self) -> None:
        """Check the env provides the joint state and a fitting action, and declare the operator's input."""
        inputs, outputs = self.input_features or {}, self.output_features or {}
        if self.state_key not in inputs:
            raise ValueError(
                f"The {self.type} policy reads the joint positions from '{self.state_key}', but the "
                f"features are {sorted(inputs)}; pass an env that provides them (e.g. --env.type="
                "robosuite_feed) or set --policy.state_key."
            )
        if ACTION not in outputs:
            raise ValueError(f"The {self.type} policy outputs '{ACTION}', but the features have none.")
        if self.robot == "panda" and inputs[self.state_key].shape[0] < 7:
            raise ValueError(
                f"--policy.robot=panda needs the 7 Panda joint positions in '{self.state_key}', got shape "
                f"{inputs[self.state_key].shape}."
            )
        if self.action_dim not in (self.n_joints, self.n_joints + 1):
            raise ValueError(
                f"The {self.type} policy commands {self.n_joints} joint velocities (+ the gripper), but the "
                f"action has {self.action_dim} entries; check --policy.robot={self.robot}."
            )
        inputs[self.latent_key] = PolicyFeature(type=FeatureType.STATE, shape=(self.axes,))
        inputs[self.buttons_key] = PolicyFeature(type=FeatureType.STATE, shape=(len(BUTTONS),))
        self.input_features = inputs
