"""The robosuite tasks in LeRobot's terms: `--env.type=robosuite_feed|pour|grasp|cook` (`configs`), what
the operator sees of each (`views`, imported with robosuite only when an env is made) and the adapter
of `robosuite_tasks`' demonstrators (`demonstrator`)."""

from lerobot_latent.tasks.robosuite.configs import (
    COOK_EPISODE_LENGTHS,
    GRASP_VARIANTS,
    RobosuiteCookConfig,
    RobosuiteFeedConfig,
    RobosuiteGraspConfig,
    RobosuitePourConfig,
    RobosuiteTaskConfig,
)

__all__ = [
    "COOK_EPISODE_LENGTHS",
    "GRASP_VARIANTS",
    "RobosuiteCookConfig",
    "RobosuiteFeedConfig",
    "RobosuiteGraspConfig",
    "RobosuitePourConfig",
    "RobosuiteTaskConfig",
]
