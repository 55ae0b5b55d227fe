"""Feed goal-ward authority of the cVAE, today's recipe against noisy-state relabeling (docs/relabeling.md).

Quick study-size data: 24 Feed demonstrations (seed 0), cVAE latent_dim 2, 2000 steps, seed 0, no
alignment; 100 states per novelty band, 4 plate layouts, seed 1. Usage: python scripts/feed_authority.py OUT
"""

import sys
from pathlib import Path

import torch
from lerobot.utils.constants import OBS_STATE

from lerobot_latent.evaluation.authority import measure_authority, save_figure
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.studies.demonstrations import record_demonstrations, save_checkpoint
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
from lerobot_latent.training.data import episode_indices, load_columns
from lerobot_latent.training.trainer import train_latent_policy

RECIPES = {
    "today": {},
    "relabel": dict(relabel_copies=5, relabel_sigma=0.05, relabel_horizon=5, relabel_task="robosuite_feed"),
}


def main() -> None:
    torch.set_num_threads(1)
    out = Path(sys.argv[1])
    dataset = record_demonstrations(out, "robosuite_feed", RobosuiteFeedConfig(), 24, 0, 1)
    states = load_columns(dataset, [OBS_STATE])[OBS_STATE].double().numpy()
    for name, recipe in RECIPES.items():
        path = out / "models" / name
        if not path.exists():
            config = LatentActionConfig(model="cvae", latent_dim=2, **recipe)
            result = train_latent_policy(config, dataset, steps=2000, seed=0, progress=False)
            save_checkpoint(result, path)
            print(name, result.metrics)
        env_cfg = RobosuiteFeedConfig(operator_axes=2, render_mode=None)
        report = measure_authority(
            path, env_cfg, states, episode_indices(dataset), per_band=100, layouts=4, seed=1
        )
        print(f"## {name}\n{report.markdown()}")
        save_figure(report, out / f"authority_{name}.png", f"Feed cVAE (quick data), {name}")


if __name__ == "__main__":
    main()
