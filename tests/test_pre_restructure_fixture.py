"""A dataset and a checkpoint saved by the code before the restructure (commit b7bb2a8, see
`tests/fixtures/pre_restructure/make_fixture.py`) load with today's code and give the same commands:
bit-identical until the run-time decoder moved to NumPy (issue 22), since then within float rounding
(`assert_same_commands`)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs.default import DatasetConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.training.train import FastTrainConfig, save_run
from lerobot_latent.training.trainer import train_latent_policy

FIXTURE = Path(__file__).parent / "fixtures" / "pre_restructure"
STICKS = [[0.0, 0.0], [0.01, 0.0], [0.5, -0.3], [-1.0, 1.0], [3.0, 0.2], [0.0, -0.7]]
STATES = [[1.2, 0.5, -0.3, -0.4, -0.6], [0.9, 0.7, -0.1, -0.8, -0.2]]


def commands(checkpoint) -> dict[str, np.ndarray]:
    """Both control paths' commands for every (state, stick) pair, as `make_fixture.py` computes them."""
    controller = LatentController.from_checkpoint(checkpoint)
    fast = [controller.step(np.array(z), np.array(q)) for q in STATES for z in STICKS]
    batch = checkpoint.preprocessor(
        {
            "observation.state": torch.tensor([q for q in STATES for _ in STICKS], dtype=torch.float32),
            "observation.latent": torch.tensor([z for _ in STATES for z in STICKS], dtype=torch.float32),
        }
    )
    lerobot = checkpoint.postprocessor(checkpoint.policy.select_action(batch)).double().numpy()
    return {"controller": np.array(fast), "select_action": lerobot}


def assert_same_commands(got: dict[str, np.ndarray], expected: dict[str, np.ndarray]) -> None:
    """The controller's float64 commands to 1e-13 relative; `select_action`'s float32 commands to a few
    float32 roundings (computed in float64 now, so closer to the exact values than before)."""
    np.testing.assert_allclose(got["controller"], expected["controller"], rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(got["select_action"], expected["select_action"], rtol=1e-6, atol=1e-7)


@pytest.fixture(scope="module")
def expected() -> dict[str, np.ndarray]:
    saved = json.loads((FIXTURE / "expected.json").read_text())
    return {path: np.array([[float.fromhex(v) for v in row] for row in rows]) for path, rows in saved.items()}


def test_a_checkpoint_saved_before_gives_the_same_commands(expected):
    got = commands(load_checkpoint(FIXTURE / "run" / "pretrained_model"))
    assert_same_commands(got, expected)
    assert np.abs(expected["controller"]).sum() > 0  # the commands are not all zero


def test_a_dataset_saved_before_trains_the_same_model(expected, tmp_path):
    torch.set_num_threads(1)
    root = tmp_path / "planar_sine"
    shutil.copytree(FIXTURE / "planar_sine", root)
    dataset = LeRobotDataset("local/planar_sine", root=root)
    config = LatentActionConfig(model="cvae", latent_dim=2)
    result = train_latent_policy(config, dataset, steps=30, batch_size=64, seed=0, progress=False)
    cfg = FastTrainConfig(dataset=DatasetConfig(repo_id="local/planar_sine"), policy=result.policy.config)
    got = commands(load_checkpoint(save_run(result, tmp_path / "run", cfg)))
    assert_same_commands(got, expected)
