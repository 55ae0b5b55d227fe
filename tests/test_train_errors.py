"""`lerobot-latent-train` on bad input: non-finite data, broken dataset roots, interrupted saves."""

import json
import logging
import shutil
from unittest import mock

import numpy as np
import pandas as pd
import pytest
import torch
from lerobot.configs.default import DatasetConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from safetensors import SafetensorError

from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.training import train as train_cli
from lerobot_latent.training.trainer import fit, train_latent_policy
from tests.test_train import run

FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (5,), "names": None},
    "action": {"dtype": "float32", "shape": (5,), "names": None},
}


def make_dataset(root, episodes: int = 4, frames: int = 8, poison=()) -> LeRobotDataset:
    """A small random dataset; `poison` lists (episode, frame, key, value) entries to write."""
    ds = LeRobotDataset.create("local/small", fps=10, root=root, use_videos=False, features=FEATURES)
    rng = np.random.default_rng(0)
    for episode in range(episodes):
        for frame in range(frames):
            values = {key: rng.normal(size=5).astype(np.float32) for key in FEATURES}
            for e, f, key, value in poison:
                if (e, f) == (episode, frame):
                    values[key][2] = value
            ds.add_frame({**values, "task": "move"})
        ds.save_episode()
    ds.finalize()
    return LeRobotDataset("local/small", root=root)


def train_args(root, out, *extra):
    return ["--dataset.repo_id=local/small", f"--dataset.root={root}", f"--output_dir={out}", *extra]


@pytest.fixture(scope="module")
def poisoned(tmp_path_factory):
    root = tmp_path_factory.mktemp("poisoned") / "ds"
    make_dataset(root, poison=[(1, 2, "action", np.nan), (3, 5, "observation.state", np.inf)])
    return root


def test_non_finite_frames_are_refused_naming_episodes_and_frames(poisoned, tmp_path):
    result = run(train_args(poisoned, tmp_path / "out", "--steps=5", "--batch_size=8"))
    assert result.returncode != 0
    assert "2 frame(s)" in result.stderr
    assert "episode 1 frame 2 (action)" in result.stderr
    assert "episode 3 frame 5 (observation.state)" in result.stderr
    assert "--drop_non_finite=true" in result.stderr
    assert not (tmp_path / "out").exists()


def test_non_finite_frames_are_dropped_only_when_asked(poisoned, tmp_path, capsys):
    dataset = LeRobotDataset("local/small", root=poisoned)
    config = LatentActionConfig(model="cae")
    result = train_latent_policy(config, dataset, steps=5, batch_size=8, drop_non_finite=True, progress=False)
    assert "Dropped 2 of 32 frames" in capsys.readouterr().out
    metrics = result.metrics
    assert metrics["n_train"] + metrics["n_test"] == 30 and np.isfinite(metrics["test_mse"])
    safety = result.postprocessor.steps[1]
    assert np.all(np.isfinite(safety.action_min + safety.action_max))


def test_a_loss_that_stops_being_finite_stops_training():
    policy_cfg = LatentActionConfig(model="ae")
    from lerobot.configs.types import FeatureType, PolicyFeature

    policy_cfg.input_features = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(5,))}
    policy_cfg.output_features = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(5,))}
    from lerobot_latent.policies.latent_action import LatentActionPolicy

    policy = LatentActionPolicy(policy_cfg)
    batch = {"observation.state": torch.randn(16, 5), "action": torch.randn(16, 5)}
    batch["action"][:, 0] = float("nan")
    with pytest.raises(FloatingPointError, match="loss is nan at step 0"):
        fit(policy, batch, steps=3, batch_size=4, progress=False)


def test_a_model_with_non_finite_weights_or_loss_is_never_saved(tmp_path, sine_dataset):
    result = train_latent_policy(LatentActionConfig(model="pca"), sine_dataset, progress=False)
    cfg = train_cli.FastTrainConfig(
        dataset=DatasetConfig(repo_id="local/planar_sine"), policy=result.policy.config
    )
    result.policy.model.decoder.bias.data[0] = float("nan")
    with pytest.raises(ValueError, match="model.decoder.bias"):
        train_cli.save_run(result, tmp_path / "run", cfg)
    assert not (tmp_path / "run").exists()
    result.policy.model.decoder.bias.data[0] = 0.0
    result.metrics["test_mse"] = float("nan")
    with pytest.raises(ValueError, match="test_mse is nan"):
        train_cli.save_run(result, tmp_path / "run", cfg)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("small") / "ds"
    make_dataset(root)
    return root


def broken_copy(small, tmp_path, kind):
    root = tmp_path / "broken"
    if kind == "empty folder":
        root.mkdir()
    elif kind == "a file":
        root.write_text("not a dataset")
    elif kind == "zero episodes":
        ds = LeRobotDataset.create("local/small", fps=10, root=root, use_videos=False, features=FEATURES)
        ds.finalize()
    else:
        shutil.copytree(small, root)
        if kind == "no info.json":
            (root / "meta" / "info.json").unlink()
        elif kind == "truncated parquet":
            data = next((root / "data").rglob("*.parquet"))
            data.write_bytes(data.read_bytes()[:200])
        elif kind == "declared shape":
            info = json.loads((root / "meta" / "info.json").read_text())
            info["features"]["action"]["shape"] = [7]
            (root / "meta" / "info.json").write_text(json.dumps(info))
    return root


@pytest.mark.parametrize(
    "kind,match",
    [
        ("empty folder", "is empty, not a LeRobot dataset"),
        ("no info.json", "has no meta/info.json"),
        ("a file", "is a file, not a dataset folder"),
        ("zero episodes", "holds no episodes"),
        ("truncated parquet", "file-000.parquet' is not a readable parquet file"),
        ("declared shape", "declares 'action' with shape (7,), but"),
    ],
)
def test_broken_dataset_roots_are_explained(small, tmp_path, kind, match):
    root = broken_copy(small, tmp_path, kind)
    with pytest.raises((ValueError, OSError)) as error:
        train_cli.open_dataset(DatasetConfig(repo_id="local/small", root=str(root)))
    assert match in str(error.value)
    if kind in ("empty folder", "no info.json", "a file", "zero episodes"):
        assert "lerobot-latent-record" in str(error.value)


def test_a_data_file_of_another_dataset_is_refused_naming_the_episode(small, tmp_path):
    root = tmp_path / "swapped"
    shutil.copytree(small, root)
    other = make_dataset(tmp_path / "other", frames=10).root  # 40 rows where the metadata says 32
    data = root / "data" / "chunk-000" / "file-000.parquet"
    data.unlink()
    data.symlink_to(other / "data" / "chunk-000" / "file-000.parquet")
    result = run(train_args(root, tmp_path / "out", "--steps=5", "--batch_size=8"))
    assert result.returncode != 0
    assert "episode 0" in result.stderr and "meta/episodes" in result.stderr
    assert not (tmp_path / "out").exists()


def test_an_episode_length_edited_to_zero_is_refused_naming_the_episode(small, tmp_path):
    root = tmp_path / "edited"
    shutil.copytree(small, root)
    (episodes_file,) = (root / "meta" / "episodes").rglob("*.parquet")
    table = pd.read_parquet(episodes_file)
    table.loc[table["episode_index"] == 2, "length"] = 0
    table.to_parquet(episodes_file)
    result = run(train_args(root, tmp_path / "out", "--steps=5", "--batch_size=8"))
    assert result.returncode != 0
    assert "episode 2" in result.stderr and "length 0" in result.stderr
    assert not (tmp_path / "out").exists()


def test_absurd_batch_size_is_refused_before_allocating(small):
    dataset = LeRobotDataset("local/small", root=small)
    with pytest.raises(ValueError, match="--batch_size 1000000000000 exceeds"):
        train_latent_policy(
            LatentActionConfig(model="ae"), dataset, steps=1, batch_size=10**12, progress=False
        )


def test_interrupted_save_is_cleaned_up_and_the_run_goes_on(small, tmp_path, capsys):
    out = tmp_path / "out"
    staging = out / ".pretrained_model.tmp"
    staging.mkdir(parents=True)
    (staging / "config.json").write_text("{")
    result = run(train_args(small, out, "--steps=2", "--batch_size=8"))
    assert result.returncode == 0, result.stderr
    assert "interrupted save" in capsys.readouterr().out
    assert (out / "pretrained_model" / "model.safetensors").exists() and not staging.exists()


def test_interrupted_save_next_to_other_files_is_explained(tmp_path):
    out = tmp_path / "out"
    (out / ".pretrained_model.tmp").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    cfg = train_cli.FastTrainConfig(
        dataset=DatasetConfig(repo_id="local/small"), policy=LatentActionConfig(), output_dir=out
    )
    with pytest.raises(FileExistsError, match=r"interrupted save .* \['notes.txt'\]"):
        cfg.validate()


def test_policy_path_with_a_class_step_is_refused(small, tmp_path, cae_checkpoint):
    ckpt = shutil.copytree(cae_checkpoint, tmp_path / "ckpt")
    marker = tmp_path / "pwned"
    post = ckpt / "policy_postprocessor.json"
    data = json.loads(post.read_text())
    data["steps"].append({"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}})
    post.write_text(json.dumps(data))
    result = run(train_args(small, tmp_path / "out", f"--policy.path={ckpt}", "--steps=1"))
    assert result.returncode != 0 and "subprocess.Popen" in result.stderr and not marker.exists()


def test_policy_path_config_error_names_the_file_and_field(small, tmp_path, cae_checkpoint):
    ckpt = shutil.copytree(cae_checkpoint, tmp_path / "ckpt")
    config = json.loads((ckpt / "config.json").read_text())
    config["deadband"] = -1.0
    (ckpt / "config.json").write_text(json.dumps(config))
    result = run(train_args(small, tmp_path / "out", f"--policy.path={ckpt}", "--steps=1"))
    assert result.returncode != 0 and "config.json" in result.stderr and "deadband" in result.stderr
    assert "Couldn't instantiate" not in result.stderr


def test_a_test_split_too_small_to_mean_anything_is_warned_about(tmp_path, caplog):
    dataset = make_dataset(tmp_path / "tiny", episodes=20, frames=1)
    with caplog.at_level(logging.WARNING):
        result = train_latent_policy(
            LatentActionConfig(model="ae"), dataset, steps=5, batch_size=8, progress=False
        )
    assert result.metrics["n_test"] == 2
    assert "holds out 2 frames (2 episodes, mean length 1)" in caplog.text
    assert "--dataset.num_episodes" in caplog.text


def test_a_test_split_of_enough_frames_is_not_warned_about(tmp_path, caplog):
    dataset = make_dataset(tmp_path / "enough", episodes=10, frames=100)
    with caplog.at_level(logging.WARNING):
        train_latent_policy(LatentActionConfig(model="ae"), dataset, steps=5, batch_size=8, progress=False)
    assert "holds out" not in caplog.text


def test_a_full_disk_while_saving_is_one_line_and_leaves_nothing(small, tmp_path):
    full = SafetensorError(
        "Error while serializing: IoError(Os { code: 28, kind: StorageFull, "
        'message: "No space left on device" })'
    )
    with mock.patch("lerobot.policies.pretrained.save_model_as_safetensor", side_effect=full):
        result = run(train_args(small, tmp_path / "out", "--steps=5", "--batch_size=8"))
    assert result.returncode == 2
    line = result.stderr.strip().splitlines()[-1]
    assert "Traceback" not in result.stderr
    assert "No space left on device" in line and "--output_dir" in line
    assert not (tmp_path / "out").exists()
