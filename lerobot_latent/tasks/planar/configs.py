"""LeRobot `EnvConfig`s of the planar simulations: `--env.type=planar_sine` and friends."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

import lerobot_latent.tasks.planar.views as views
from lerobot_latent.foundations.operator_contract import TaskView
from lerobot_latent.foundations.task_contract import Demonstrator
from lerobot_latent.tasks.base import LatentTaskConfig, check_start_noise


def _state_action_features(dim: int) -> dict[str, PolicyFeature]:
    return {
        "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(dim,)),
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(dim,)),
    }


@dataclass
class PlanarTaskConfig(LatentTaskConfig):
    """Common fields of the planar tasks.

    Args:
        posture_spread: Spread (rad) of the random redundant postures that episodes start from.
        start_noise: Perturbed starts: standard deviation (rad) of the Gaussian noise added to every joint
            of each episode's start, after `posture_spread` (which keeps the start on the task's curve or
            grip), drawn from the reset seed. 0 (the default): today's starts. Sizes measured for
            demonstrations with coverage: docs/tasks.md, "Demonstrations with coverage".
        max_joint_velocity: Joint-velocity limit of the arm (rad/s), also the action-space bound.
        link_length: Length of each of the equal links.
    """

    fps: int = 10
    episode_length: int = 100
    num_episodes: int = 100
    posture_spread: float = 0.1
    start_noise: float = 0.0
    max_joint_velocity: float = 1.0
    link_length: float = 1.0
    features_map: dict[str, str] = field(default_factory=lambda: {"agent_pos": OBS_STATE, ACTION: ACTION})

    def __post_init__(self):
        check_start_noise(self.start_noise)
        super().__post_init__()

    def action_velocity_of(self) -> tuple[int, ...]:
        """Every action entry is the velocity of the joint angle of the same index (`q ← q + a·dt`)."""
        return tuple(range(self.features[ACTION].shape[0]))

    @property
    def robot_type(self) -> str:
        return "planar_arm"

    @property
    def task_gym_id(self) -> str:
        return f"lerobot_latent/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "dt": 1.0 / self.fps,
            "posture_spread": self.posture_spread,
            "start_noise": self.start_noise,
            "max_joint_velocity": self.max_joint_velocity,
            "link_length": self.link_length,
        }


@EnvConfig.register_subclass("planar_sine")
@dataclass
class PlanarSineEnvConfig(PlanarTaskConfig):
    """Sine: a 5-joint arm moves its end effector along a sine wave (1-DoF latent).

    Args:
        wave_amplitude: Amplitude of the sine wave.
        wave_wavelength: Wavelength of the sine wave.
        wave_half_width: The wave spans x in [-half_width, half_width]. The default stretch holds a
            trough and a crest; over much longer stretches the joint-space direction that moves the
            end effector along the wave turns by more than 90°, and learned latents fold (README).
        speed_min: Slowest mean demonstration speed along the wave (units/s).
        speed_max: Fastest mean demonstration speed along the wave (units/s).
    """

    task: str = "PlanarSine-v0"
    wave_amplitude: float = 0.5
    wave_wavelength: float = 3.0
    wave_half_width: float = 1.0
    speed_min: float = 0.2
    speed_max: float = 0.6
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _state_action_features(5))

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "amplitude": self.wave_amplitude,
            "wavelength": self.wave_wavelength,
            "half_width": self.wave_half_width,
        }

    def make_demonstrator(self) -> Demonstrator:
        from lerobot_latent.tasks.planar.sine import SineDemonstrator

        return SineDemonstrator(speed_range=(self.speed_min, self.speed_max))

    def make_view(self) -> TaskView:
        return views.SineView()


@EnvConfig.register_subclass("planar_rotate")
@dataclass
class PlanarRotateEnvConfig(PlanarTaskConfig):
    """Rotate: two 5-joint arms hold a box and rotate it about a fixed point (1-DoF latent).

    Args:
        posture_spread: Spread (rad) of the redundant postures that episodes start from. 0 by default:
            each arm starts from the inverse-kinematics solution seeded at its home posture, so the
            postures are a function of the box pose. With random postures of 10 joints, 100 episodes
            cannot cover the posture space and held-out episodes become extrapolations (README).
        speed_min: Slowest mean angular speed of the box (rad/s).
        speed_max: Fastest mean angular speed of the box (rad/s).
    """

    task: str = "PlanarRotate-v0"
    posture_spread: float = 0.0
    speed_min: float = 0.1
    speed_max: float = 0.3
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _state_action_features(10))

    @property
    def robot_type(self) -> str:
        return "planar_arm_pair"

    def make_demonstrator(self) -> Demonstrator:
        from lerobot_latent.tasks.planar.rotate import RotateDemonstrator

        return RotateDemonstrator(speed_range=(self.speed_min, self.speed_max))

    def make_view(self) -> TaskView:
        return views.RotateView()


@EnvConfig.register_subclass("planar_circle")
@dataclass
class PlanarCircleEnvConfig(PlanarTaskConfig):
    """Circle: a 5-joint arm moves its end effector along and between concentric circles (2-DoF latent).

    Args:
        speed_min: Slowest mean end-effector speed (units/s).
        speed_max: Fastest mean end-effector speed (units/s).
    """

    task: str = "PlanarCircle-v0"
    operator_axes: int = 2
    speed_min: float = 0.2
    speed_max: float = 0.5
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _state_action_features(5))

    def make_demonstrator(self) -> Demonstrator:
        from lerobot_latent.tasks.planar.circle import CircleDemonstrator

        return CircleDemonstrator(speed_range=(self.speed_min, self.speed_max))

    def make_view(self) -> TaskView:
        return views.CircleView()


@EnvConfig.register_subclass("planar_reach")
@dataclass
class PlanarReachEnvConfig(PlanarTaskConfig):
    """Reach: a 5-joint arm reaches from a start posture to a goal in a region (1-DoF latent).

    125 episodes of 80 steps make the paper's 10,000 state-action pairs.

    Args:
        posture_spread: Spread (rad) of the start posture.
        speed: Cruise speed of the end effector (units/s).
    """

    task: str = "PlanarReach-v0"
    episode_length: int = 80
    num_episodes: int = 125
    posture_spread: float = 0.05
    speed: float = 0.6
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _state_action_features(5))

    def make_demonstrator(self) -> Demonstrator:
        from lerobot_latent.tasks.planar.reach import ReachDemonstrator

        return ReachDemonstrator(speed=self.speed)

    def make_view(self) -> TaskView:
        return views.ReachView()
