"""What every study does with its demonstrations: record them once, save the model trained on them, and
measure later states against them. Each step keeps its result on disk, complete or not at all, so that
`--resume=true` continues an interrupted study from what it has."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.recording.commit import read_commit
from lerobot_latent.recording.record import (
    DatasetRecordConfig,
    RecordConfig,
    RecordingStopped,
    record_dataset,
)
from lerobot_latent.tasks.base import LatentTaskConfig
from lerobot_latent.training.trainer import TrainResult


class StudyInterrupted(Exception):
    """A study stopped by Ctrl-C (or SIGTERM) while a step ran; what finished before is kept."""


def record_demonstrations(
    output_dir: Path,
    name: str,
    env: LatentTaskConfig,
    num_episodes: int,
    seed: int,
    workers: int,
    dart_noise: float = 0.0,
) -> LeRobotDataset:
    """The scripted demonstrations of `env` in `output_dir/datasets/<name>` (repo id `local/<name>`),
    with DART-style noise of `dart_noise` on the executed actions (`--dataset.dart_noise`).

    A finished recording is reused; an interrupted one (a root or parallel shards holding fewer
    episodes) is continued with the seeds an uninterrupted one would have drawn (`--resume=true` of the
    recorder). Raises `StudyInterrupted` if the recording is stopped by a signal before it is complete.
    """
    root = output_dir / "datasets" / name
    commit = read_commit(root) if root.is_dir() else None
    if commit is None or commit["episodes"] < num_episodes:
        dataset = DatasetRecordConfig(
            repo_id=f"local/{name}", root=str(root), num_episodes=num_episodes, dart_noise=dart_noise
        )
        workers = min(workers, num_episodes)
        record = RecordConfig(env=env, dataset=dataset, seed=seed, num_workers=workers, resume=True)
        try:
            recorded = record_dataset(record)
        except RecordingStopped:
            recorded = None
        if recorded is None or recorded.num_episodes < num_episodes:
            raise StudyInterrupted(f"recording the {name} demonstrations")
    return LeRobotDataset(f"local/{name}", root=root)


def save_checkpoint(result: TrainResult, path: Path, trained: dict | None = None) -> Path:
    """Save a trained policy with its processors (a `--policy.path` checkpoint), and `trained` (what a
    study reports about the training) in `<path>.json`. The checkpoint is written to a staging folder
    renamed into place once complete, after the JSON, so that `saved_training` finds both or neither."""
    staging = path.with_name(f".{path.name}.tmp")
    shutil.rmtree(staging, ignore_errors=True)
    for part in (result.policy, result.preprocessor, result.postprocessor):
        part.save_pretrained(staging)
    if trained is not None:
        info = path.with_name(f"{path.name}.json")
        info.with_name(f".{info.name}.tmp").write_text(json.dumps(trained, indent=2))
        os.replace(info.with_name(f".{info.name}.tmp"), info)
    if path.exists():
        shutil.rmtree(path)
    os.replace(staging, path)
    return path


def saved_training(path: Path) -> dict | None:
    """What `save_checkpoint` stored next to a complete checkpoint at `path`, or `None` if it has none."""
    info = path.with_name(f"{path.name}.json")
    return json.loads(info.read_text()) if path.is_dir() and info.is_file() else None


def demonstration_coverage(dataset_root: str | Path) -> StateCoverage:
    """The coverage of the robot states of demonstrations saved by `record_demonstrations`."""
    root = Path(dataset_root)
    return StateCoverage.from_dataset(LeRobotDataset(f"local/{root.name}", root=root))
