"""Loading a policy config leaves nothing in the temp dir (LeRobot 0.4.4's `PreTrainedConfig.from_pretrained`
leaks one `tmp*.json` per load; `load_policy_config` is the project's one way to load)."""

import sys
import tempfile
from pathlib import Path

import pytest
from lerobot.configs.policies import PreTrainedConfig

from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.checkpoints.validation import parse_policy_config
from lerobot_latent.foundations.policy_config import load_policy_config
from lerobot_latent.operators.oracle import load_interface
from lerobot_latent.policies.latent_action.modeling_latent_action import LatentActionPolicy
from lerobot_latent.runtime.controller import LatentController
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.teleop.session import TeleopConfig


@pytest.fixture
def temp_dir(tmp_path, monkeypatch) -> Path:
    """A temp dir of the test's own (other processes write to /tmp too), as `tempfile` finds it."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def entries(folder: Path) -> list[str]:
    return sorted(path.name for path in folder.iterdir())


def test_lerobots_own_load_leaks_a_file(cae_checkpoint, temp_dir):
    """Why the helper exists (if LeRobot fixes this, the helper can go)."""
    PreTrainedConfig.from_pretrained(cae_checkpoint)
    assert len(entries(temp_dir)) == 1 and entries(temp_dir)[0].endswith(".json")


def test_the_same_config_as_lerobots_with_overrides(cae_checkpoint, temp_dir):
    overrides = ["--latent_dim=3", "--device=cpu"]
    ours = load_policy_config(cae_checkpoint, cli_overrides=overrides)
    assert ours == PreTrainedConfig.from_pretrained(cae_checkpoint, cli_overrides=overrides)
    assert type(ours).__name__ == "LatentActionConfig" and ours.latent_dim == 3


def test_no_load_of_a_checkpoint_leaves_a_file(cae_checkpoint, temp_dir, monkeypatch):
    before = entries(temp_dir)
    load_policy_config(cae_checkpoint)
    parse_policy_config(cae_checkpoint)
    LatentActionPolicy.from_pretrained(cae_checkpoint)  # no config given: SafeLoadingPolicy loads it
    load_checkpoint(cae_checkpoint)
    LatentController.from_pretrained(cae_checkpoint)
    load_interface(cae_checkpoint)
    argv = ["lerobot-latent-teleop", f"--policy.path={cae_checkpoint}", "--policy.latent_dim=3"]
    monkeypatch.setattr(sys, "argv", argv)
    assert TeleopConfig(env=PlanarSineEnvConfig()).policy.latent_dim == 3
    assert entries(temp_dir) == before == []


def test_a_folder_without_config_json_is_an_error(tmp_path, temp_dir):
    with pytest.raises(FileNotFoundError, match="config.json not found in"):
        load_policy_config(tmp_path)
    assert entries(temp_dir) == []
