"""Latent alignment (the paper's Algorithm 1, line 3): Procrustes onto the task's stick directions."""

import json
import subprocess
import sys
from unittest import mock

import numpy as np
import pytest
import torch
from lerobot.utils.constants import OBS_STATE

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.tasks.planar import kinematics
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.training.align import main as align_main
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.stick_alignment import (
    ALIGNMENT_TASKS,
    align,
    alignment_error_deg,
    procrustes_rotation,
)


def test_procrustes_recovers_a_known_rotation():
    rng = np.random.default_rng(0)
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    directions = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    # Effects whose latent axes are the designated directions turned by `rotation`, with a scale per
    # state and noise: the stick must be turned back by the same rotation.
    effects = np.stack([s * directions @ rotation.T for s in rng.uniform(0.5, 2.0, 40)])
    effects += rng.normal(0, 0.01, effects.shape)
    estimate = procrustes_rotation(effects, directions)
    np.testing.assert_allclose(estimate, rotation, atol=0.02)
    assert alignment_error_deg(np.einsum("bkd,de->bke", effects, estimate), directions) < 2


def test_alignment_undoes_a_flipped_stick_on_sine(cae_checkpoint, sine_dataset):
    checkpoint = load_checkpoint(cae_checkpoint)
    env = PlanarSineEnvConfig().make_env().unwrapped
    decoder = LatentDecoder(checkpoint.policy, checkpoint.preprocessor, checkpoint.postprocessor, 1.0)
    states = load_columns(sine_dataset, [OBS_STATE])[OBS_STATE][::30].double().numpy()
    task = ALIGNMENT_TASKS["planar_sine"]
    first = align(decoder, env, states, task, env.dt)
    assert first["error_after_deg"] < 90
    checkpoint.policy.model.latent_rotation.mul_(-1.0)  # flip the stick: right now moves left
    report = align(decoder, env, states, task, env.dt)
    assert report["error_before_deg"] > 90 > report["error_after_deg"]
    assert report["error_after_deg"] == pytest.approx(first["error_after_deg"], abs=1e-6)
    # Both decoding paths follow the stored alignment: stick right moves the end effector right.
    controller = LatentController.from_checkpoint(checkpoint)
    q = states[0]
    moved = kinematics.end_effector(q + controller.step(np.array([1.0]), q) * env.dt, env.link_length)
    assert moved[0] > kinematics.end_effector(q, env.link_length)[0]


def test_align_cli_writes_an_aligned_checkpoint(cae_checkpoint, sine_dataset, tmp_path, capsys):
    out = tmp_path / "aligned"
    command = [
        sys.executable,
        "-m",
        "lerobot_latent.training.align",
        f"--policy.path={cae_checkpoint}",
        "--env.type=planar_sine",
        f"--dataset.repo_id={sine_dataset.repo_id}",
        f"--dataset.root={sine_dataset.root}",
        f"--output_dir={out}",
        "--num_states=50",
    ]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((out / "alignment.json").read_text())
    assert report["error_after_deg"] <= report["error_before_deg"] + 1e-9
    aligned = load_checkpoint(out / "pretrained_model")
    torch.testing.assert_close(
        aligned.policy.model.latent_rotation, torch.tensor(report["rotation"], dtype=torch.float32)
    )
    # The refusals, in this process (the same `main`): the existing output (one line, exit 2), a task
    # without designated directions.
    with mock.patch.object(sys, "argv", command[2:]), pytest.raises(SystemExit) as refused:
        align_main()
    assert refused.value.code == 2 and "already exists" in capsys.readouterr().err
    unknown = [arg.replace("planar_sine", "robosuite_pour").replace(str(out), f"{out}2") for arg in command]
    with mock.patch.object(sys, "argv", unknown[2:]), pytest.raises(ValueError, match="designated stick"):
        align_main()
    assert not (tmp_path / "aligned2").exists()
