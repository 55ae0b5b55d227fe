"""Tasks: registering this package makes every `--env.type=` of lerobot-latent known to LeRobot."""

import lerobot_latent.tasks.robosuite  # noqa: F401  (--env.type=robosuite_*, without importing robosuite)
from lerobot_latent.tasks import planar
from lerobot_latent.tasks.base import Demonstrator, EpisodeSpec, LatentTaskConfig

__all__ = ["Demonstrator", "EpisodeSpec", "LatentTaskConfig", "planar"]
