"""lerobot-latent: learned latent actions (Losey et al., ICRA 2020) as a LeRobot policy plugin.

- `lerobot_latent.policies.latent_action`: the policy (PCA, AE, VAE, cAE, cVAE).
- `lerobot_latent.training`: the fast in-memory trainer (`lerobot-latent-train`).
- `lerobot_latent.teleop`: the real-time joystick path (`LatentController`).
- `lerobot_latent.tasks`: planar simulations and their scripted demonstrators.
- `lerobot_latent.recording`: demonstrations into LeRobot datasets (`lerobot-latent-record`).
- `lerobot_latent.checkpoints`: checks run before loading a checkpoint (`lerobot-latent-check-checkpoint`).
- `lerobot_latent.operators`: simulated operators and the env wrapper that puts one in every task.
- `lerobot_latent.interfaces`: the operator-input path and the baseline interfaces' building blocks.
- `lerobot_latent.evaluation`: the paper's §V (`lerobot-latent-reproduce`).
- `lerobot_latent.studies`: the paper's user studies in silico (`lerobot-latent-study`).
"""

from typing import Any

__all__ = ["LatentController"]


def __getattr__(name: str) -> Any:
    # Lazy, so that `import lerobot_latent.tasks` does not load the policy and torch.
    if name == "LatentController":
        from lerobot_latent.runtime.controller import LatentController

        return LatentController
    raise AttributeError(f"module 'lerobot_latent' has no attribute {name!r}")
