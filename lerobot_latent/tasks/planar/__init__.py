"""The paper's planar simulations (§V): gymnasium envs, scripted demonstrators and LeRobot configs."""

import gymnasium as gym

from lerobot_latent.tasks.planar.configs import (
    PlanarCircleEnvConfig,
    PlanarReachEnvConfig,
    PlanarRotateEnvConfig,
    PlanarSineEnvConfig,
)

_ENTRY_POINTS = {
    "PlanarSine-v0": "lerobot_latent.tasks.planar.sine:PlanarSineEnv",
    "PlanarRotate-v0": "lerobot_latent.tasks.planar.rotate:PlanarRotateEnv",
    "PlanarCircle-v0": "lerobot_latent.tasks.planar.circle:PlanarCircleEnv",
    "PlanarReach-v0": "lerobot_latent.tasks.planar.reach:PlanarReachEnv",
}

for _name, _entry_point in _ENTRY_POINTS.items():
    if f"lerobot_latent/{_name}" not in gym.registry:
        gym.register(id=f"lerobot_latent/{_name}", entry_point=_entry_point)

__all__ = ["PlanarCircleEnvConfig", "PlanarReachEnvConfig", "PlanarRotateEnvConfig", "PlanarSineEnvConfig"]
