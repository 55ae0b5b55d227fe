"""`lerobot-latent-align`: align a trained latent_action checkpoint's axes with the stick.

Example:
    lerobot-latent-align --policy.path=outputs/train/cvae/pretrained_model --env.type=robosuite_feed \\
        --dataset.repo_id=local/robosuite_feed --dataset.root=DIR --output_dir=outputs/train/cvae_aligned

Estimates each latent axis's task-space motion over the dataset's states and rotates the stick axes
onto the task's designated directions (orthogonal Procrustes, `lerobot_latent.training.stick_alignment`). The
aligned checkpoint is written to `<output_dir>/pretrained_model/` (the input is never modified), with
`alignment.json`: the alignment error before and after (mean angle between each stick axis's motion and
its direction, degrees) and the rotation.
"""

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from lerobot.configs import parser
from lerobot.configs.default import DatasetConfig
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import OBS_STATE

import lerobot_latent.tasks  # noqa: F401  (registers every --env.type of lerobot-latent)
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.foundations.cli import OutputExistsError, run_cli
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.stick_alignment import ALIGNMENT_TASKS, align
from lerobot_latent.training.train import PRETRAINED_MODEL_DIR, open_dataset

ALIGNMENT_FILE = "alignment.json"


@dataclass
class AlignConfig:
    """`lerobot-latent-align` configuration.

    Args:
        policy_path: The latent_action checkpoint to align (`--policy.path=`).
        env: The task whose designated stick directions to align with (`--env.type=...`).
        dataset: The demonstrations whose states the alignment averages over.
        output_dir: Run folder of the aligned checkpoint; must not exist yet.
        num_states: States sampled (evenly) from the dataset.
    """

    dataset: DatasetConfig
    env: EnvConfig = field(default_factory=lambda: EnvConfig.get_choice_class("planar_sine")())
    output_dir: Path | None = None
    num_states: int = 500
    policy_path: Path | None = None

    def validate(self) -> None:
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            self.policy_path = Path(policy_path)
        if self.policy_path is None:
            raise ValueError("Pass the checkpoint to align with --policy.path=<pretrained_model folder>.")
        if self.env.type not in ALIGNMENT_TASKS:
            raise ValueError(
                f"--env.type={self.env.type} has no designated stick directions; choose one of "
                f"{sorted(ALIGNMENT_TASKS)}."
            )
        if self.output_dir is None:
            raise ValueError("Pass --output_dir=<new folder> for the aligned checkpoint.")
        if self.output_dir.exists():
            raise OutputExistsError(
                f"--output_dir '{self.output_dir}' already exists; choose a new folder or delete it."
            )
        if self.num_states < 2:
            raise ValueError(f"--num_states must be at least 2, got {self.num_states}.")

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


def align_checkpoint(cfg: AlignConfig) -> dict:
    """Align, save the new checkpoint and `alignment.json`; return the alignment report."""
    cfg.validate()
    checkpoint = load_checkpoint(cfg.policy_path)
    env = cfg.env.make_env().unwrapped
    decoder = LatentDecoder(
        checkpoint.policy, checkpoint.preprocessor, checkpoint.postprocessor, env.max_joint_velocity
    )
    states = load_columns(open_dataset(cfg.dataset), [OBS_STATE])[OBS_STATE]
    picks = np.linspace(0, len(states) - 1, min(cfg.num_states, len(states))).round().astype(int)
    report = align(
        decoder, env, states[picks].double().numpy(), ALIGNMENT_TASKS[cfg.env.type], 1 / cfg.env.fps
    )
    env.close()
    cfg.output_dir.mkdir(parents=True)
    staging = cfg.output_dir / f".{PRETRAINED_MODEL_DIR}.tmp"
    for part in (checkpoint.policy, checkpoint.preprocessor, checkpoint.postprocessor):
        part.save_pretrained(staging)
    os.replace(staging, cfg.output_dir / PRETRAINED_MODEL_DIR)
    report = {"env": cfg.env.type, "policy_path": str(cfg.policy_path), **report}
    (cfg.output_dir / ALIGNMENT_FILE).write_text(json.dumps(report, indent=2))
    print(
        f"Alignment error {report['error_before_deg']:.1f}° -> {report['error_after_deg']:.1f}°; "
        f"aligned checkpoint in {cfg.output_dir / PRETRAINED_MODEL_DIR}"
    )
    return report


@parser.wrap()
def align_cli(cfg: AlignConfig) -> dict:
    return align_checkpoint(cfg)


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(1)
    run_cli(align_cli)


if __name__ == "__main__":
    main()
