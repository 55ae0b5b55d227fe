"""What every study does with its demonstrations: record them once, save the model trained on them, and
measure later states against them."""

from __future__ import annotations

from pathlib import Path

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.tasks.base import LatentTaskConfig
from lerobot_latent.training.trainer import TrainResult


def record_demonstrations(
    output_dir: Path, name: str, env: LatentTaskConfig, num_episodes: int, seed: int, workers: int
) -> LeRobotDataset:
    """The scripted demonstrations of `env` in `output_dir/datasets/<name>` (repo id `local/<name>`),
    recorded unless that folder already exists."""
    root = output_dir / "datasets" / name
    if not root.exists():
        dataset = DatasetRecordConfig(repo_id=f"local/{name}", root=str(root), num_episodes=num_episodes)
        record_dataset(
            RecordConfig(env=env, dataset=dataset, seed=seed, num_workers=min(workers, num_episodes))
        )
    return LeRobotDataset(f"local/{name}", root=root)


def save_checkpoint(result: TrainResult, path: Path) -> Path:
    """Save a trained policy with its processors (a `--policy.path` checkpoint)."""
    for part in (result.policy, result.preprocessor, result.postprocessor):
        part.save_pretrained(path)
    return path


def demonstration_coverage(dataset_root: str | Path) -> StateCoverage:
    """The coverage of the robot states of demonstrations saved by `record_demonstrations`."""
    root = Path(dataset_root)
    return StateCoverage.from_dataset(LeRobotDataset(f"local/{root.name}", root=root))
