"""LeRobot plugin entry point.

LeRobot 0.4.4 imports every installed distribution whose name starts with `lerobot_policy_`, as the
module of exactly that name. Importing this module registers `--policy.type=latent_action`, the
teleoperation interfaces `--policy.type=end_effector|shared_autonomy`, latent actions with shared
autonomy `--policy.type=la_sa` and every `--env.type` of lerobot-latent.
"""

import lerobot_latent.tasks  # noqa: F401
from lerobot_latent.policies.end_effector import EndEffectorConfig, EndEffectorPolicy
from lerobot_latent.policies.la_sa import LaSaConfig, LaSaPolicy
from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig, SharedAutonomyPolicy

__all__ = [
    "EndEffectorConfig",
    "EndEffectorPolicy",
    "LaSaConfig",
    "LaSaPolicy",
    "LatentActionConfig",
    "LatentActionPolicy",
    "SharedAutonomyConfig",
    "SharedAutonomyPolicy",
]
