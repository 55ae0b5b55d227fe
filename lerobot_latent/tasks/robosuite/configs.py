"""LeRobot `EnvConfig`s of the robosuite tasks (`--env.type=robosuite_feed|pour|grasp|cook`).

This module imports neither robosuite nor `robosuite_tasks`, so registering the configs costs LeRobot's
CLIs nothing; `robosuite_tasks` (which registers the tasks with robosuite and gymnasium) is imported only
when an env (`lerobot_latent.operators.env.make_task_env`), a demonstrator or a view is made. New tasks (e.g.
Cook, Grasp) subclass `RobosuiteTaskConfig` and extend `gym_kwargs` with `{**super().gym_kwargs, ...}`,
so the time limit, render mode and operator reach them too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from lerobot_latent.foundations.operator_contract import TaskView
from lerobot_latent.foundations.task_contract import Demonstrator, VectorFeature
from lerobot_latent.tasks.base import LatentTaskConfig, check_start_noise
from lerobot_latent.tasks.robosuite.demonstrator import ScriptedDemonstrator

#: Arm joint positions plus the gripper opening; arm joint velocities plus the gripper button.
STATE_DIM = ACTION_DIM = 8


@dataclass
class RobosuiteTaskConfig(LatentTaskConfig):
    """Common fields of the robosuite tasks (a Panda under joint-velocity control).

    Args:
        max_joint_velocity: Bound of the arm's joint-velocity actions, rad/s.
        start_noise: Perturbed starts: standard deviation (rad) of the Gaussian noise added to every arm
            joint of the home pose at each reset, drawn from the reset seed (0, the default: every episode
            starts at home, as in the paper's studies). Sizes measured for demonstrations with coverage (0.05;
            Pour 0.02): docs/tasks.md, "Demonstrations with coverage".
        camera_name: Camera observed as `pixels` (e.g. "agentview"); `None` for state only.
        image_size: Height and width of the camera images.
    """

    fps: int = 20
    operator_axes: int = 2
    max_joint_velocity: float = 1.0
    start_noise: float = 0.0
    camera_name: str | None = None
    image_size: int = 128
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {"agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE, ACTION: ACTION}
    )

    #: Size of the task's `environment_state`.
    environment_state_dim = 0

    def __post_init__(self):
        check_start_noise(self.start_noise)
        self.features = {
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(self.environment_state_dim,)),
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,)),
        }
        if self.camera_name is not None:
            key = f"pixels/{self.camera_name}"
            self.features[key] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
            )
            self.features_map = {**self.features_map, key: f"{OBS_IMAGES}.{self.camera_name}"}
        super().__post_init__()

    def action_velocity_of(self) -> tuple[int | None, ...]:
        """Action entries 0-6 are the velocities of the joint positions 0-6; the gripper button (7) is
        copied (the state's entry 7, the gripper opening, is no integral of it)."""
        return (*range(STATE_DIM - 1), None)

    @property
    def robot_type(self) -> str:
        return "panda"

    def vector_features(self, env: gym.Env) -> dict[str, VectorFeature]:
        """The env's `VectorLayout`s (robosuite_tasks' own terms) as `VectorFeature`s."""
        return {
            key: VectorFeature(layout.description, layout.names, layout.units)
            for key, layout in super().vector_features(env).items()
        }

    @property
    def task_gym_id(self) -> str:
        return f"robosuite_tasks/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "episode_length": self.episode_length,
            "control_freq": self.fps,
            "max_joint_velocity": self.max_joint_velocity,
            "start_noise": self.start_noise,
            "camera_name": self.camera_name,
            "image_size": self.image_size,
        }


@EnvConfig.register_subclass("robosuite_feed")
@dataclass
class RobosuiteFeedConfig(RobosuiteTaskConfig):
    """Feed (the paper's study 1, HARMONIC-style eating): bring the held fork above one of three morsels.

    The defaults record 80 episodes of 5 s at 20 Hz: 400 s of demonstration (the paper used < 7 min).

    Args:
        success_radius: Horizontal tolerance of "directly above the morsel", m.
        hold_steps: Steps the fork must stay above the morsel to succeed.
    """

    task: str = "Feed-v0"
    episode_length: int = 100
    num_episodes: int = 80
    success_radius: float = 0.015
    hold_steps: int = 5
    environment_state_dim = 12

    @property
    def gym_kwargs(self) -> dict:
        return {**super().gym_kwargs, "success_radius": self.success_radius, "hold_steps": self.hold_steps}

    def make_demonstrator(self) -> Demonstrator:
        from robosuite_tasks.demonstrators import FeedDemonstrator

        return ScriptedDemonstrator(FeedDemonstrator())

    def make_view(self) -> TaskView:
        from lerobot_latent.tasks.robosuite.views import FeedView

        return FeedView()


@EnvConfig.register_subclass("robosuite_pour")
@dataclass
class RobosuitePourConfig(RobosuiteTaskConfig):
    """Pour (the paper's cooking study): pour a requested fraction of a cup of balls into a bowl.

    The defaults record 46 episodes of 9 s at 20 Hz: 414 s of demonstration (the paper used < 7 min).

    Args:
        num_balls: Balls in the cup (the liquid proxy), at least 20.
        pour_tolerance: Largest accepted |poured - requested| fraction.
        spill_tolerance: Largest accepted spilled fraction.
    """

    task: str = "Pour-v0"
    episode_length: int = 180
    num_episodes: int = 46
    num_balls: int = 40
    pour_tolerance: float = 0.1
    spill_tolerance: float = 0.1
    environment_state_dim = 8

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "num_balls": self.num_balls,
            "pour_tolerance": self.pour_tolerance,
            "spill_tolerance": self.spill_tolerance,
        }

    def make_demonstrator(self) -> Demonstrator:
        from robosuite_tasks.demonstrators import PourDemonstrator

        return ScriptedDemonstrator(PourDemonstrator())

    def make_view(self) -> TaskView:
        from lerobot_latent.tasks.robosuite.views import PourView

        return PourView()


#: Objects of `robosuite_grasp` (`robosuite_tasks.grasp_objects.DESIGNS`, listed here without robosuite).
GRASP_VARIANTS = ("bottle", "drill", "spray")


@EnvConfig.register_subclass("robosuite_grasp")
@dataclass
class RobosuiteGraspConfig(RobosuiteTaskConfig):
    """Grasp (the paper's appendix, "dexterous manipulation"): grasp an object in a hidden style, lift it.

    The defaults record 20 episodes of 5.5 s at 20 Hz per object: 110 s of demonstration (the paper used
    < 2 min per object).

    Args:
        task_variant: The object: "bottle", "drill" or "spray".
        lift_height: Lift needed for success, m.
        hold_time: Time the lifted grasp must last, s.
        style_tolerance: Largest accepted |achieved - commanded| grasp style.
        style_levels: 0: each episode's style is uniform in [-1, 1]; n > 0: one of n evenly spaced styles,
            the (reset seed mod n)-th (see `robosuite_tasks.grasp.Grasp`).
    """

    task: str = "Grasp-v0"
    task_variant: str = "drill"
    episode_length: int = 110
    num_episodes: int = 20
    lift_height: float = 0.10
    hold_time: float = 1.0
    style_tolerance: float = 0.2
    style_levels: int = 0
    environment_state_dim = 7

    def __post_init__(self):
        if self.task_variant not in GRASP_VARIANTS:
            raise ValueError(
                f"Unknown --env.task_variant={self.task_variant!r} for robosuite_grasp. "
                f"Valid variants: {list(GRASP_VARIANTS)}."
            )
        super().__post_init__()

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "task_variant": self.task_variant,
            "lift_height": self.lift_height,
            "hold_time": self.hold_time,
            "style_tolerance": self.style_tolerance,
            "style_levels": self.style_levels,
        }

    def make_demonstrator(self) -> Demonstrator:
        from robosuite_tasks.grasp_demonstrator import GraspDemonstrator

        return ScriptedDemonstrator(GraspDemonstrator())

    def make_view(self) -> TaskView:
        from lerobot_latent.tasks.robosuite.views import GraspView

        return GraspView()


# --- robosuite_cook -------------------------------------------------------------------------------
#: Sub-tasks of `robosuite_cook`, and the steps (at 20 Hz) each mode's episodes last by default.
COOK_EPISODE_LENGTHS = {"eggs": 480, "flour": 440, "apple": 260, "recipe": 1160}


@EnvConfig.register_subclass("robosuite_cook")
@dataclass
class RobosuiteCookConfig(RobosuiteTaskConfig):
    """Cook (the paper's study 2, "apple pie"): eggs, flour and an apple from a shelf into a bowl.

    The defaults record 7 recipe episodes of 58 s at 20 Hz: 406 s of demonstration (the paper used
    < 7 min).

    Args:
        subtask: "eggs", "flour", "apple" or "recipe" (all three without breaks).
        rearrange: Place the bowl and the bin anywhere in their regions (as for the paper's full recipe).
        episode_length: Steps per episode; `None` takes the sub-task's default (`COOK_EPISODE_LENGTHS`).
        grasp_tolerance: Largest grip-site distance from a grasp point for the grasp assist, m.
    """

    task: str = "Cook-v0"
    subtask: str = "recipe"
    rearrange: bool = False
    episode_length: int | None = None
    num_episodes: int = 7
    grasp_tolerance: float = 0.02
    environment_state_dim = 24

    def __post_init__(self):
        if self.subtask not in COOK_EPISODE_LENGTHS:
            raise ValueError(
                f"Unknown --env.subtask={self.subtask!r}; valid subtasks: {', '.join(COOK_EPISODE_LENGTHS)}."
            )
        if self.episode_length is None:
            self.episode_length = COOK_EPISODE_LENGTHS[self.subtask]
        super().__post_init__()

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "subtask": self.subtask,
            "rearrange": self.rearrange,
            "grasp_tolerance": self.grasp_tolerance,
        }

    def make_demonstrator(self) -> Demonstrator:
        from robosuite_tasks.cook_demonstrator import CookDemonstrator

        return ScriptedDemonstrator(CookDemonstrator())

    def make_view(self) -> TaskView:
        from lerobot_latent.tasks.robosuite.views import CookView

        return CookView()
