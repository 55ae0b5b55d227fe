"""Tasks: registering this package makes every `--env.type=` of lerobot-latent known to LeRobot."""

import gymnasium as gym

import lerobot_latent.tasks.robosuite  # noqa: F401  (--env.type=robosuite_*, without importing robosuite)
from lerobot_latent.foundations.operator_contract import TASK_ENV_ID
from lerobot_latent.foundations.task_contract import Demonstrator, EpisodeSpec
from lerobot_latent.tasks import planar
from lerobot_latent.tasks.base import LatentTaskConfig

if TASK_ENV_ID not in gym.registry:
    gym.register(id=TASK_ENV_ID, entry_point="lerobot_latent.operators.env:make_task_env")

__all__ = ["Demonstrator", "EpisodeSpec", "LatentTaskConfig", "planar"]
