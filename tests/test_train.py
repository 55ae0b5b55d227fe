"""`lerobot-latent-train`: the fast in-memory trainer."""

import io
import json
import subprocess
import sys
from contextlib import redirect_stderr
from dataclasses import dataclass
from unittest import mock

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import get_policy_class

from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.training import train as train_cli
from lerobot_latent.training.data import split_by_episode
from lerobot_latent.training.trainer import train_latent_policy
from tests.conftest import record_sine

TRAIN = [sys.executable, "-m", "lerobot_latent.training.train"]


@dataclass
class Outcome:
    returncode: int
    stderr: str


def run(args: list[str]) -> Outcome:
    """Run `lerobot-latent-train` in this process (imports once); errors come back as the CLI shows them:
    a usage error as its one-line message and exit status, any other as the exception's message."""
    stderr = io.StringIO()
    with mock.patch.object(sys, "argv", ["lerobot-latent-train", *args]), redirect_stderr(stderr):
        try:
            train_cli.main()
        except SystemExit as stop:
            return Outcome(stop.code, stderr.getvalue())
        except Exception as error:
            return Outcome(1, f"{type(error).__name__}: {error}")
    return Outcome(0, "")


def test_cli_writes_lerobot_layout_and_metrics(tmp_path, sine_dataset):
    out = tmp_path / "run"
    result = subprocess.run(
        [
            *TRAIN,
            "--dataset.repo_id=local/planar_sine",
            f"--dataset.root={sine_dataset.root}",
            "--policy.model=cvae",
            "--steps=200",
            "--batch_size=64",
            f"--output_dir={out}",
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    files = {p.name for p in (out / "pretrained_model").iterdir()}
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= files
    assert any(name.endswith("normalizer_processor.safetensors") for name in files)
    metrics = json.loads((out / "train_metrics.json").read_text())
    assert set(metrics) == {"model", "test_mse", "train_mse", "steps", "train_time_s", "n_train", "n_test"}
    assert metrics["model"] == "cvae" and metrics["steps"] == 200
    assert metrics["n_train"] + metrics["n_test"] == sine_dataset.num_frames
    policy = get_policy_class("latent_action").from_pretrained(out / "pretrained_model")
    assert policy.config.model == "cvae"


def test_test_split_holds_out_whole_episodes():
    episodes = np.repeat(np.arange(10), 5)
    train, test = split_by_episode(episodes, 0.2, seed=0)
    assert set(episodes[train]).isdisjoint(episodes[test])
    assert len(set(episodes[test])) == 2 and len(train) + len(test) == 50


def test_closed_form_pca_is_the_optimal_linear_reconstruction(sine_dataset):
    result = train_latent_policy(LatentActionConfig(model="pca"), sine_dataset, progress=False)
    actions = np.stack(sine_dataset.hf_dataset.with_format("numpy")["action"]).astype(np.float64)
    # PCA is fitted on normalized train actions; gradient descent on the same linear AE can't do better.
    gd = train_latent_policy(
        LatentActionConfig(model="pca"), sine_dataset, steps=1500, closed_form_pca=False, progress=False
    )
    assert result.metrics["steps"] == 0
    assert result.metrics["train_mse"] <= gd.metrics["train_mse"] * 1.01
    assert result.metrics["train_mse"] < np.var(actions, axis=0).sum() / actions.shape[1]


def test_state_conditioning_beats_pca_on_sine(sine_dataset):
    """A smoke check of the paper's H1 on a small dataset and a short budget."""
    torch.manual_seed(0)
    pca = train_latent_policy(LatentActionConfig(model="pca"), sine_dataset, progress=False)
    cae = train_latent_policy(LatentActionConfig(model="cae"), sine_dataset, steps=1500, progress=False)
    assert cae.metrics["test_mse"] < 0.3 * pca.metrics["test_mse"]


def test_missing_dataset_root_says_how_to_record(tmp_path):
    result = run(["--dataset.repo_id=local/none", f"--dataset.root={tmp_path / 'none'}", "--steps=1"])
    assert result.returncode == 2 and "lerobot-latent-record" in result.stderr


def test_existing_output_dir_is_not_overwritten(tmp_path, sine_dataset):
    result = run(
        [
            "--dataset.repo_id=local/planar_sine",
            f"--dataset.root={sine_dataset.root}",
            f"--output_dir={tmp_path}",
        ]
    )
    assert result.returncode == 2 and "already exists" in result.stderr


@pytest.mark.parametrize(
    "present,missing",
    [("observation.state", "no 'action' feature"), ("action", "conditions on ['observation.state']")],
)
def test_dataset_without_state_or_action_is_refused(tmp_path, present, missing):
    root = tmp_path / "partial"
    ds = LeRobotDataset.create(
        "local/partial",
        fps=10,
        root=root,
        use_videos=False,
        features={present: {"dtype": "float32", "shape": (5,), "names": None}},
    )
    for _ in range(3):
        ds.add_frame({present: np.zeros(5, dtype=np.float32), "task": "idle"})
    ds.save_episode()
    ds.finalize()
    result = run(["--dataset.repo_id=local/partial", f"--dataset.root={root}", "--steps=1"])
    assert result.returncode != 0 and missing in result.stderr


def test_checkpoint_with_other_feature_shapes_is_refused(tmp_path, cae_checkpoint):
    from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig  # noqa: F401

    other = tmp_path / "other"
    ds = LeRobotDataset.create(
        "local/other",
        fps=10,
        root=other,
        use_videos=False,
        features={
            "observation.state": {"dtype": "float32", "shape": (7,), "names": None},
            "action": {"dtype": "float32", "shape": (7,), "names": None},
        },
    )
    for episode in range(2):
        for _ in range(3):
            ds.add_frame(
                {
                    "observation.state": np.zeros(7, np.float32),
                    "action": np.zeros(7, np.float32),
                    "task": f"e{episode}",
                }
            )
        ds.save_episode()
    ds.finalize()
    result = run(
        [
            "--dataset.repo_id=local/other",
            f"--dataset.root={other}",
            f"--policy.path={cae_checkpoint}",
            f"--output_dir={tmp_path / 'out'}",
            "--steps=1",
        ]
    )
    assert result.returncode != 0 and "has shape (5,)" in result.stderr and "(7,)" in result.stderr


def test_policy_path_that_is_not_latent_action_is_refused(tmp_path, sine_dataset):
    (tmp_path / "config.json").write_text(json.dumps({"type": "act"}))
    result = run(
        [
            "--dataset.repo_id=local/planar_sine",
            f"--dataset.root={sine_dataset.root}",
            f"--policy.path={tmp_path}",
            f"--output_dir={tmp_path / 'out'}",
        ]
    )
    assert result.returncode != 0 and "not a latent_action checkpoint" in result.stderr


def test_continuing_from_a_checkpoint(tmp_path, sine_dataset, cae_checkpoint):
    result = run(
        [
            "--dataset.repo_id=local/planar_sine",
            f"--dataset.root={sine_dataset.root}",
            f"--policy.path={cae_checkpoint}",
            f"--output_dir={tmp_path / 'out'}",
            "--steps=20",
        ]
    )
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "out" / "train_metrics.json").read_text())["model"] == "cae"


def test_recording_with_few_episodes_cannot_split(tmp_path):
    ds = record_sine(tmp_path / "one", num_episodes=1)
    with pytest.raises(ValueError, match="at least 2 episodes"):
        train_latent_policy(LatentActionConfig(model="ae"), ds, steps=1, progress=False)


def test_config_file_with_overrides(tmp_path, sine_dataset):
    result = run(
        [
            "--config_path=configs/train_sine_cvae.json",
            f"--dataset.root={sine_dataset.root}",
            "--steps=30",
            f"--output_dir={tmp_path / 'out'}",
        ]
    )
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "out" / "train_metrics.json").read_text())
    assert metrics["model"] == "cvae" and metrics["steps"] == 30


class FakeHub:
    """Stands in for `huggingface_hub.HfApi` (no network in tests)."""

    uploads: list = []

    def __init__(self, fail: bool = False):
        self.fail = fail

    def create_repo(self, repo_id, private=None, exist_ok=False):
        if self.fail:
            raise ConnectionError("Hub unreachable")
        return type("Repo", (), {"repo_id": repo_id})()

    def upload_folder(self, repo_id, folder_path, **kwargs):
        FakeHub.uploads.append({p.name: p.read_text() for p in folder_path.iterdir() if p.suffix == ".md"})
        return type("Info", (), {"repo_url": type("Url", (), {"url": f"https://hub/{repo_id}"})()})()


@pytest.mark.parametrize("fail", [False, True])
def test_push_uploads_checkpoint_with_model_card_or_explains(
    monkeypatch, capsys, tmp_path, sine_dataset, fail
):
    from lerobot_latent.training import train as train_module

    monkeypatch.setattr(train_module, "HfApi", lambda: FakeHub(fail=fail))
    config = LatentActionConfig(model="cae", repo_id="me/sine_cae", push_to_hub=True)
    result = train_latent_policy(config, sine_dataset, steps=5, progress=False)
    cfg = train_module.FastTrainConfig(
        dataset=train_module.DatasetConfig(repo_id="local/planar_sine"), policy=config
    )
    checkpoint = train_module.save_run(result, tmp_path / "run", cfg)
    FakeHub.uploads.clear()
    train_module.push_run(result, checkpoint, "local/planar_sine")
    out = capsys.readouterr().out
    assert (checkpoint / "model.safetensors").exists()
    if fail:
        assert "Could not push" in out and "huggingface-cli upload me/sine_cae" in out
    else:
        card = FakeHub.uploads[0]["README.md"]
        assert "cAE" in card and "local/planar_sine" in card and "move the end effector" in card
