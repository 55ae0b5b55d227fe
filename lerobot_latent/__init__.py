"""lerobot-latent: learned latent actions (Losey et al., ICRA 2020) as a LeRobot policy plugin.

- `lerobot_latent.policies.latent_action`: the policy (PCA, AE, VAE, cAE, cVAE).
- `lerobot_latent.training`: the fast in-memory trainer (`lerobot-latent-train`).
- `lerobot_latent.teleop`: the real-time joystick path (`LatentController`).
- `lerobot_latent.tasks`: planar simulations and their scripted demonstrators.
- `lerobot_latent.recording`: demonstrations into LeRobot datasets (`lerobot-latent-record`).
"""

from typing import Any

__all__ = ["LatentController"]


def __getattr__(name: str) -> Any:
    # Lazy, so that `import lerobot_latent.tasks` does not load the policy and torch.
    if name == "LatentController":
        from lerobot_latent.teleop.controller import LatentController

        return LatentController
    raise AttributeError(f"module 'lerobot_latent' has no attribute {name!r}")
