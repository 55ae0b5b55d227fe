"""The acceptance path: LeRobot's own `lerobot-train` trains the plugin policy offline."""

import shutil
import subprocess
import sys

import numpy as np
from lerobot.policies.factory import get_policy_class

from lerobot_latent import LatentController


def test_lerobot_train_trains_a_latent_action_policy(tmp_path, sine_dataset):
    lerobot_train = shutil.which("lerobot-train") or str(
        __import__("pathlib").Path(sys.executable).parent / "lerobot-train"
    )
    out = tmp_path / "out"
    result = subprocess.run(
        [
            lerobot_train,
            "--policy.type=latent_action",
            "--policy.model=cvae",
            "--dataset.repo_id=local/planar_sine",
            f"--dataset.root={sine_dataset.root}",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--steps=20",
            "--batch_size=64",
            "--num_workers=0",
            f"--output_dir={out}",
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    policy = get_policy_class("latent_action").from_pretrained(checkpoint)
    assert policy.config.model == "cvae"
    controller = LatentController.from_pretrained(checkpoint)
    command = controller.step(np.array([0.5]), np.array([1.2, 0.5, -0.3, -0.4, -0.6]))
    assert command.shape == (5,) and np.all(np.isfinite(command))
