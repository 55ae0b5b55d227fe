"""`lerobot-latent-train`: train a latent_action policy in memory, in seconds instead of minutes.

Example:
    lerobot-latent-train --dataset.repo_id=local/planar_sine --dataset.root=DIR \\
        --policy.type=latent_action --policy.model=cvae --output_dir=outputs/train/cvae

Flags mirror `lerobot-train` (`--dataset.*`, `--policy.*`, `--policy.path`, `--output_dir`, `--steps`,
`--batch_size`, `--seed`). The checkpoint is written to `<output_dir>/pretrained_model/` in LeRobot's
layout, so `lerobot-eval --policy.path=...` and `from_pretrained` load it unchanged; the metrics go to
`<output_dir>/train_metrics.json` (MSEs in action units).
"""

import datetime as dt
import json
import logging
import math
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus
import torch
from huggingface_hub import HfApi
from lerobot.configs import parser
from lerobot.configs.default import DatasetConfig
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.checkpoints.validation import parse_policy_config, validate_checkpoint
from lerobot_latent.foundations.checkpoint_files import (
    check_latent_action_dir,
    resolve_checkpoint_dir,
    root_cause,
)
from lerobot_latent.foundations.cli import DiskFullError, OutputExistsError, is_disk_full, run_cli
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.training.data import check_dataset_root
from lerobot_latent.training.trainer import TrainResult, train_latent_policy

PRETRAINED_MODEL_DIR = "pretrained_model"
METRICS_FILE = "train_metrics.json"


@dataclass
class FastTrainConfig:
    """`lerobot-latent-train` configuration.

    Args:
        dataset: LeRobot dataset to train on (`--dataset.repo_id`, `--dataset.root`).
        policy: The latent_action policy (`--policy.type=latent_action --policy.model=...`), or an
            existing checkpoint to continue from (`--policy.path=...`).
        output_dir: Run folder; must not exist yet. Default: `outputs/train/<date>_<model>`.
        steps: Optimizer steps (the paper trains ~15k).
        batch_size: Minibatch size.
        seed: Seed of initialization, minibatches and the episode split.
        test_fraction: Fraction of episodes held out for the test MSE.
        closed_form_pca: Fit `pca` by SVD (exact) instead of gradient descent.
        num_threads: Torch CPU threads; tiny MLPs run fastest on one.
        drop_non_finite: Train without the frames holding a NaN or inf (and recompute the statistics
            without them) instead of refusing the dataset; the number dropped is printed.
    """

    dataset: DatasetConfig
    policy: PreTrainedConfig | None = None
    output_dir: Path | None = None
    steps: int = 15_000
    batch_size: int = 256
    seed: int = 1000
    test_fraction: float = 0.1
    closed_form_pca: bool = True
    num_threads: int = 1
    drop_non_finite: bool = False

    def validate(self) -> None:
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            # Every file is checked before LeRobot parses any (no imported code, no poisoned numbers).
            path = resolve_checkpoint_dir(policy_path)
            check_latent_action_dir(path)
            validate_checkpoint(path)
            self.policy = parse_policy_config(path, cli_overrides=parser.get_cli_overrides("policy"))
            self.policy.pretrained_path = path
        if not isinstance(self.policy, LatentActionConfig):
            got = "nothing" if self.policy is None else f"--policy.type={self.policy.type}"
            raise ValueError(
                f"lerobot-latent-train trains latent_action policies, got {got}. "
                "Pass --policy.type=latent_action or --policy.path=<latent_action checkpoint>."
            )
        self.policy.device = "cpu"
        if self.steps < 1 or self.batch_size < 1:
            raise ValueError("--steps and --batch_size must be positive.")
        if self.policy.push_to_hub and not self.policy.repo_id:
            raise ValueError("--policy.push_to_hub=true needs --policy.repo_id=<user>/<name>.")
        if self.output_dir is None:
            stamp = dt.datetime.now().strftime("%Y-%m-%d/%H-%M-%S")
            self.output_dir = Path("outputs/train") / f"{stamp}_latent_action_{self.policy.model}"
        if self.output_dir.exists():
            clean_interrupted_save(self.output_dir)
        if self.output_dir.exists():
            raise OutputExistsError(
                f"--output_dir '{self.output_dir}' already exists; a run never overwrites another. "
                "Choose a new --output_dir or delete the old one."
            )

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


def clean_interrupted_save(output_dir: Path) -> None:
    """Remove what a save killed midway left (staging files only), or explain it next to other files."""
    staging = {f".{PRETRAINED_MODEL_DIR}.tmp", f".{METRICS_FILE}.tmp"}
    entries = {path.name for path in output_dir.iterdir()} if output_dir.is_dir() else set()
    if not entries & staging or PRETRAINED_MODEL_DIR in entries:
        return
    others = sorted(entries - staging)
    if others:
        raise FileExistsError(
            f"--output_dir '{output_dir}' holds an interrupted save (.{PRETRAINED_MODEL_DIR}.tmp, no "
            f"{PRETRAINED_MODEL_DIR}/) next to other files {others}. Delete the folder or choose a new "
            "--output_dir."
        )
    for name in entries:
        path = output_dir / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    output_dir.rmdir()
    print(
        f"Removed an interrupted save in '{output_dir}' (.{PRETRAINED_MODEL_DIR}.tmp without "
        f"{PRETRAINED_MODEL_DIR}/: an earlier run stopped while saving); training again."
    )


def open_dataset(cfg: DatasetConfig) -> LeRobotDataset:
    """Open the dataset, with a clear message when a local root is missing, empty or damaged."""
    if cfg.root is not None:
        check_dataset_root(cfg.repo_id, cfg.root)
    try:
        return LeRobotDataset(cfg.repo_id, root=cfg.root, revision=cfg.revision, episodes=cfg.episodes)
    except Exception as error:
        where = f"--dataset.root '{cfg.root}'" if cfg.root is not None else f"'{cfg.repo_id}' (Hub)"
        raise ValueError(
            f"Could not open the dataset {where}: {type(error).__name__}: {root_cause(error)}. Check that it "
            "was fully recorded (meta/info.json, meta/episodes/, data/), or record it again."
        ) from error


def check_finite_result(result: TrainResult) -> None:
    """Refuse to save a model whose loss or weights are not finite (it would command NaN)."""
    for name in ("train_mse", "test_mse"):
        if not math.isfinite(result.metrics.get(name, math.nan)):
            raise ValueError(
                f"Not saving: the {name} is {result.metrics.get(name)}, so the model is broken. Check the "
                "dataset for extreme values or lower --policy.optimizer_lr."
            )
    for name, tensor in result.policy.state_dict().items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"Not saving: the model's {name} holds non-finite values.")


def save_run(result: TrainResult, output_dir: Path, cfg: FastTrainConfig) -> Path:
    """Write `pretrained_model/` and `train_metrics.json`; nothing half-written survives a crash.

    A model whose loss or weights are not finite is refused before anything is written; a full disk
    removes what was written and raises `DiskFullError`.
    """
    check_finite_result(result)
    output_dir.mkdir(parents=True, exist_ok=False)
    try:
        staging = output_dir / f".{PRETRAINED_MODEL_DIR}.tmp"
        result.policy.save_pretrained(staging)
        result.preprocessor.save_pretrained(staging)
        result.postprocessor.save_pretrained(staging)
        with open(staging / "fast_train_config.json", "w") as f, draccus.config_type("json"):
            draccus.dump(cfg, f, indent=4)
        final = output_dir / PRETRAINED_MODEL_DIR
        os.replace(staging, final)
        metrics_tmp = output_dir / f".{METRICS_FILE}.tmp"
        metrics_tmp.write_text(json.dumps(result.metrics, indent=2))
        os.replace(metrics_tmp, output_dir / METRICS_FILE)
    except Exception as error:
        if not is_disk_full(error):
            raise
        shutil.rmtree(output_dir)  # created above: everything in it is this save's
        raise DiskFullError(
            f"No space left on device while saving the checkpoint into --output_dir '{output_dir}'; nothing "
            "was kept. Free some space (or choose an --output_dir on another disk) and train again."
        ) from error
    return final


def push_run(result: TrainResult, checkpoint_dir: Path, dataset_repo_id: str) -> None:
    """Upload the checkpoint with its model card, as LeRobot's `push_model_to_hub` does."""
    config = result.policy.config
    card = result.policy.generate_model_card(dataset_repo_id, config.type, config.license, config.tags)
    upload_dir = checkpoint_dir.parent / ".hub_upload"
    shutil.copytree(checkpoint_dir, upload_dir)
    card.save(str(upload_dir / "README.md"))
    try:
        api = HfApi()
        repo_id = api.create_repo(repo_id=config.repo_id, private=config.private, exist_ok=True).repo_id
        info = api.upload_folder(
            repo_id=repo_id,
            folder_path=upload_dir,
            commit_message="Upload latent_action policy",
            allow_patterns=["*.safetensors", "*.json", "*.md"],
        )
        print(f"Pushed to {info.repo_url.url}")
    except Exception as error:
        print(
            f"Could not push to the Hub ({type(error).__name__}: {error}). The checkpoint is saved in "
            f"{checkpoint_dir}; push it later with `huggingface-cli upload {config.repo_id} {upload_dir}`."
        )
        return
    shutil.rmtree(upload_dir)


@parser.wrap()
def train(cfg: FastTrainConfig) -> TrainResult:
    cfg.validate()
    torch.set_num_threads(cfg.num_threads)
    dataset = open_dataset(cfg.dataset)
    result = train_latent_policy(
        cfg.policy,
        dataset,
        steps=cfg.steps,
        batch_size=cfg.batch_size,
        seed=cfg.seed,
        test_fraction=cfg.test_fraction,
        closed_form_pca=cfg.closed_form_pca,
        drop_non_finite=cfg.drop_non_finite,
    )
    checkpoint_dir = save_run(result, cfg.output_dir, cfg)
    m = result.metrics
    print(
        f"{m['model']}: test MSE {m['test_mse']:.3e}, train MSE {m['train_mse']:.3e} (action units), "
        f"{m['steps']} steps in {m['train_time_s']:.1f} s -> {checkpoint_dir}"
    )
    if cfg.policy.push_to_hub:
        push_run(result, checkpoint_dir, cfg.dataset.repo_id)
    return result


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    # `--policy.type=latent_action` is the only choice, so it is implied unless a checkpoint is given.
    if not any(arg.startswith(("--policy.type", "--policy.path", "--config_path")) for arg in sys.argv[1:]):
        sys.argv.insert(1, "--policy.type=latent_action")
    run_cli(train)


if __name__ == "__main__":
    main()
