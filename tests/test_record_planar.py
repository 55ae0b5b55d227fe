"""`lerobot-latent-record` on the planar Sine task."""

import subprocess
import sys
from unittest import mock

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.recording import record as record_module
from tests.conftest import record_sine


def test_recorded_dataset_loads_with_lerobot(sine_dataset):
    assert sine_dataset.meta.info["codebase_version"] == "v3.0"
    assert sine_dataset.num_episodes == 30
    assert sine_dataset.num_frames == 3000
    assert sine_dataset.features["observation.state"]["shape"] == (5,)
    assert sine_dataset.features["action"]["shape"] == (5,)
    assert sine_dataset.features["goal"]["names"] == ["direction", "speed"]
    assert sine_dataset.meta.robot_type == "planar_arm"
    item = sine_dataset[0]
    assert item["task"].startswith("move the end effector")
    # Stored pairs follow the dynamics: s_{t+1} = s_t + a_t * dt.
    s0, s1 = sine_dataset[0]["observation.state"], sine_dataset[1]["observation.state"]
    np.testing.assert_allclose(s1, s0 + sine_dataset[0]["action"] * 0.1, atol=1e-5)


def test_recording_is_deterministic_for_a_seed(tmp_path):
    a = record_sine(tmp_path / "a", num_episodes=2, seed=3)
    b = record_sine(tmp_path / "b", num_episodes=2, seed=3)
    c = record_sine(tmp_path / "c", num_episodes=2, seed=4)
    states = [np.stack(d.hf_dataset.with_format("numpy")["observation.state"]) for d in (a, b, c)]
    np.testing.assert_array_equal(states[0], states[1])
    assert not np.allclose(states[0], states[2])


def test_recording_refuses_an_existing_root(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="never overwrites"):
        record_sine(tmp_path / "taken", num_episodes=1)


def test_cli_records_and_rejects_a_task_without_demonstrator(tmp_path):
    root = tmp_path / "cli"
    cmd = [sys.executable, "-m", "lerobot_latent.recording.record", "--env.type=planar_sine"]
    out = subprocess.run(
        [*cmd, "--dataset.repo_id=local/sine", f"--dataset.root={root}", "--dataset.num_episodes=2"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert LeRobotDataset("local/sine", root=root).num_episodes == 2
    # The refusal, in this process (the same `main`).
    argv = [
        "lerobot-latent-record",
        "--env.type=pusht",
        "--dataset.repo_id=local/x",
        f"--dataset.root={tmp_path / 'x'}",
    ]
    refused = pytest.raises(ValueError, match=r"has no scripted demonstrator.*planar_sine")
    with mock.patch.object(sys, "argv", argv), refused:
        record_module.main()
