"""Shared fixtures: small datasets and checkpoints that the project generates itself (no downloads)."""

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402
from lerobot.configs.default import DatasetConfig  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

import lerobot_policy_latent_action  # noqa: E402, F401  (what LeRobot's plugin discovery imports)
from lerobot_latent.policies.latent_action import LatentActionConfig  # noqa: E402
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig  # noqa: E402
from lerobot_latent.training.train import FastTrainConfig, save_run  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402

torch.set_num_threads(1)


def record_sine(root, num_episodes: int, seed: int = 0, **env_kwargs) -> LeRobotDataset:
    cfg = RecordConfig(
        env=PlanarSineEnvConfig(**env_kwargs),
        dataset=DatasetRecordConfig(repo_id="local/planar_sine", root=str(root), num_episodes=num_episodes),
        seed=seed,
    )
    record_dataset(cfg)
    return LeRobotDataset("local/planar_sine", root=root)


@pytest.fixture(scope="session")
def sine_dataset(tmp_path_factory) -> LeRobotDataset:
    """30 Sine episodes (3000 state-action pairs)."""
    root = tmp_path_factory.mktemp("data") / "planar_sine"
    return record_sine(root, num_episodes=30)


@pytest.fixture(scope="session")
def cae_checkpoint(tmp_path_factory, sine_dataset):
    """A briefly trained cAE saved in LeRobot's pretrained_model layout."""
    result = train_latent_policy(
        LatentActionConfig(model="cae"), sine_dataset, steps=300, batch_size=128, progress=False
    )
    run_dir = tmp_path_factory.mktemp("runs") / "cae"
    cfg = FastTrainConfig(dataset=DatasetConfig(repo_id="local/planar_sine"), policy=result.policy.config)
    return save_run(result, run_dir, cfg)


#: A tiny eating study through its CLI: 2 participants, 1 trial each, 4 demonstrations (two recording
#: workers), 50 training steps, 2 s per trial.
TINY_EATING = [
    sys.executable,
    "-m",
    "lerobot_latent.studies.study",
    "--study=eating",
    "--quick=true",
    "--eating.participants=2",
    "--eating.trials=1",
    "--eating.familiarization=0",
    "--eating.demonstrations=4",
    "--eating.train_steps=50",
    "--eating.time_limit_s=2",
]


@pytest.fixture(scope="session")
def tiny_eating_study(tmp_path_factory) -> Path:
    """The output folder of one uninterrupted `TINY_EATING` run (read it; copy it to change it)."""
    output_dir = tmp_path_factory.mktemp("study") / "uninterrupted"
    subprocess.run([*TINY_EATING, f"--output_dir={output_dir}"], check=True, capture_output=True, timeout=900)
    return output_dir
