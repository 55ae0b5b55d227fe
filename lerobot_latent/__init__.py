"""lerobot-latent: learned latent actions (Losey et al., ICRA 2020) as a LeRobot policy plugin.

Rooms, from the ground floor up (each imports only rooms below it):

- `foundations`: contracts of tasks and operators, the operator-input path, checkpoint-file gate, CLI errors.
- `tasks`: planar simulations and the robosuite adapter (configs, demonstrators, operator views).
- `policies`: `latent_action` (PCA, AE, VAE, cAE, cVAE) and the baselines `end_effector`, `shared_autonomy`.
- `checkpoints`: checks and loading of checkpoints (`lerobot-latent-check-checkpoint`, `-make-interface`).
- `runtime`: the decoder at run time (`LatentController`, the evaluation's decoders).
- `operators`: simulated people and the env wrapper that puts one in every task.
- `recording`: demonstrations into LeRobot datasets (`lerobot-latent-record`).
- `training`: the fast trainer (`lerobot-latent-train`) and the stick alignment (`lerobot-latent-align`).
- `coverage`: how far states are from the demonstrations.
- `evaluation`: the paper's §V (`lerobot-latent-reproduce`).
- `studies`, `teleop`, `demo`: the user studies in silico, interactive sessions, `make demo`.
"""

from typing import Any

__all__ = ["LatentController"]


def __getattr__(name: str) -> Any:
    # Lazy, so that `import lerobot_latent.tasks` does not load the policy and torch.
    if name == "LatentController":
        from lerobot_latent.runtime.controller import LatentController

        return LatentController
    raise AttributeError(f"module 'lerobot_latent' has no attribute {name!r}")
