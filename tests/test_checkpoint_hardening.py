"""Checkpoint loading, round 2: special files, the safety step on LeRobot's path, dtypes and values, and a
checker that never crashes and agrees with the loaders."""

import json
import os
import shutil
import subprocess

import pytest
import torch
from lerobot.envs.configs import EnvConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from lerobot_latent import LatentController
from lerobot_latent.checkpoints import check
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.policies.end_effector import EndEffectorConfig
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig
from tests.test_checkpoint_safety import BROKEN, POST, PRE, edit_json, edit_tensors, stats_file

MODEL = "model.safetensors"


@pytest.fixture
def ckpt(cae_checkpoint, tmp_path):
    """A private copy of the session's cAE checkpoint, to break."""
    return shutil.copytree(cae_checkpoint, tmp_path / "pretrained_model")


def lerobot_load(path, policy_type="latent_action"):
    """LeRobot's own loading order (`lerobot-eval`, `lerobot-record --policy.path`)."""
    policy = get_policy_class(policy_type).from_pretrained(path)
    return make_pre_post_processors(policy.config, pretrained_path=str(path))


def run_checker(path):
    """`lerobot-latent-check-checkpoint --path=PATH`: its exit status."""
    return check.check(check.CheckCheckpointConfig(path=str(path)))


LOADERS = {
    "controller": LatentController.from_pretrained,
    "load_checkpoint": load_checkpoint,
    "lerobot": lerobot_load,
    "checker": run_checker,
}


def outcome(load, path):
    """What `load(path)` does: ("refused", message) or ("loaded", "").

    A FIFO blocks whoever opens it for reading (safetensors' reader even holds the GIL). A writer process
    per FIFO opens it as soon as a reader does, so that the loader sees an empty file instead of
    hanging; a writer that got through means the loader opened the FIFO, and fails the test.
    """
    fifos = [file for file in path.iterdir() if file.is_fifo()]
    writers = [subprocess.Popen(["sh", "-c", f': > "{fifo}"']) for fifo in fifos]
    try:
        status = load(path)
        result = ("refused", f"exit status {status}") if status == 1 else ("loaded", "")
    except Exception as error:
        result = ("refused", str(error))
    opened = []
    for fifo, writer in zip(fifos, writers, strict=True):
        try:
            writer.wait(timeout=0.5)
            opened.append(fifo.name)
        except subprocess.TimeoutExpired:
            writer.kill()
            writer.wait()
    assert not opened, f"{load} opened the FIFO(s) {opened}"
    return result


def fifo_instead(file):
    file.unlink()
    os.mkfifo(file)


SPECIAL_FILES = ["config.json", MODEL, PRE, POST, "post_stats"]


@pytest.mark.parametrize("target", SPECIAL_FILES)
@pytest.mark.parametrize("loader", LOADERS)
def test_a_fifo_is_refused_before_it_is_opened(ckpt, target, loader, capsys):
    file = stats_file(ckpt, "policy_postprocessor") if target == "post_stats" else ckpt / target
    fifo_instead(file)
    verdict, message = outcome(LOADERS[loader], ckpt)
    assert verdict == "refused"
    shown = message if loader != "checker" else capsys.readouterr().out
    assert file.name in shown and "FIFO" in shown and "not a regular file" in shown


@pytest.mark.parametrize("target", [MODEL, "post_stats"])
@pytest.mark.parametrize("loader", LOADERS)
def test_a_link_out_of_the_folder_is_refused(ckpt, tmp_path, target, loader):
    file = stats_file(ckpt, "policy_postprocessor") if target == "post_stats" else ckpt / target
    outside = tmp_path / "elsewhere.safetensors"
    shutil.move(file, outside)  # the very same bytes, but outside the folder
    file.symlink_to(outside)
    verdict, message = outcome(LOADERS[loader], ckpt)
    assert verdict == "refused"
    if loader != "checker":
        assert f"a symbolic link to '{outside}', outside the checkpoint folder" in message


def test_a_link_to_a_device_is_refused(ckpt):
    (ckpt / MODEL).unlink()
    (ckpt / MODEL).symlink_to("/dev/zero")
    with pytest.raises(ValueError, match="outside the checkpoint folder"):
        LatentController.from_pretrained(ckpt)


def test_a_link_inside_the_folder_to_a_fifo_is_refused_and_to_a_file_accepted(ckpt):
    (ckpt / MODEL).rename(ckpt / "weights.bin")
    (ckpt / MODEL).symlink_to("weights.bin")
    LatentController.from_pretrained(ckpt)
    os.mkfifo(ckpt / "pipe")
    (ckpt / MODEL).unlink()
    (ckpt / MODEL).symlink_to("pipe")
    assert outcome(LatentController.from_pretrained, ckpt)[0] == "refused"


def drop_safety(data):
    data["steps"] = [s for s in data["steps"] if s.get("registry_name") != "latent_action_safety"]


def safety_first(data):
    data["steps"].sort(key=lambda step: step.get("registry_name") != "latent_action_safety")


@pytest.fixture(params=["latent_action", "end_effector", "shared_autonomy"])
def any_ckpt(request, cae_checkpoint, tmp_path):
    if request.param == "latent_action":
        return shutil.copytree(cae_checkpoint, tmp_path / "pretrained_model")
    config = EndEffectorConfig() if request.param == "end_effector" else SharedAutonomyConfig()
    return make_interface(config, EnvConfig.get_choice_class("robosuite_feed")(), tmp_path / request.param)


def policy_type(path):
    return json.loads((path / "config.json").read_text())["type"]


def test_lerobots_path_loads_every_policy_type_with_its_safety_step(any_ckpt):
    lerobot_load(any_ckpt, policy_type(any_ckpt))


def test_lerobots_path_refuses_a_postprocessor_without_the_safety_step(any_ckpt):
    edit_json(any_ckpt / POST, drop_safety)
    with pytest.raises(ValueError, match="no 'latent_action_safety' step.*restore it after the unnormalizer"):
        lerobot_load(any_ckpt, policy_type(any_ckpt))


def test_lerobots_path_refuses_the_safety_step_before_the_unnormalizer(ckpt):
    edit_json(ckpt / POST, safety_first)
    match = r"'latent_action_safety' \(step 0\) must come after the unnormalizer"
    with pytest.raises(ValueError, match=match):
        lerobot_load(ckpt)


def as_dtype(name, dtype):
    def change(tensors):
        tensors[name] = tensors[name].to(dtype)

    return change


def set_value(name, value):
    def change(tensors):
        tensors[name] = torch.full_like(tensors[name], value)

    return change


def set_entry(name, index, value):
    def change(tensors):
        tensors[name][index] = value

    return change


def eps(value):
    def change(data):
        next(s for s in data["steps"] if "normalizer" in s["registry_name"])["config"]["eps"] = value

    return change


def device(value):
    def change(data):
        next(s for s in data["steps"] if s["registry_name"] == "device_processor")["config"]["device"] = value

    return change


def nest(depth):
    def change(file):
        file.write_text("[" * depth + "]" * depth)

    change.writes_file = True
    return change


#: (file, change, what the refusal names) that the first round accepted.
NEW_BROKEN = [
    (MODEL, as_dtype("model.decoder.0.weight", torch.int64), "model.decoder.0.weight: dtype torch.int64"),
    (MODEL, as_dtype("model.decoder.4.bias", torch.float16), "model.decoder.4.bias: dtype torch.float16"),
    (MODEL, as_dtype("model.latent_scale", torch.bool), "model.latent_scale: dtype torch.bool"),
    (MODEL, set_value("model.latent_scale", 0.0), "model.latent_scale: must be positive"),
    (MODEL, set_value("model.latent_scale", -1.0), "model.latent_scale: must be positive"),
    ("pre_stats", as_dtype("observation.state.mean", torch.float64), "observation.state.mean: dtype"),
    ("post_stats", as_dtype("action.std", torch.int64), "action.std: dtype torch.int64"),
    ("pre_stats", set_entry("observation.state.std", 2, 0.0), "observation.state.std: must be positive"),
    ("post_stats", set_entry("action.std", 0, -1.0), "action.std: must be non-negative"),
    ("pre_stats", as_dtype("goal.max", torch.bool), "goal.max: dtype torch.bool"),
    ("post_stats", lambda tensors: tensors.update({"action.q50": torch.zeros(4)}), "action.q50: shape (4,)"),
    ("post_stats", lambda tensors: tensors.update({"action.weird": torch.zeros(5)}), "action.weird: not a"),
    (PRE, eps(-1e9), "normalizer_processor.eps: must be a small positive number"),
    (POST, eps(-1e9), "unnormalizer_processor.eps: must be a small positive number"),
    (POST, eps(0.5), "unnormalizer_processor.eps"),
    (POST, device("cuda"), "device_processor.device: 'cuda' is not available on this machine"),
    (PRE, device("cuda:0"), "device_processor.device: 'cuda:0' is not available"),
    (POST, safety_first, "must come after the unnormalizer"),
    (PRE, nest(100_000), "nested too deeply"),
    (POST, nest(100_000), "nested too deeply"),
    ("config.json", nest(100_000), "nested too deeply"),
]


def break_checkpoint(ckpt, target, change):
    """Apply `change` to the file `target` of `ckpt` (a JSON, a safetensors, or the raw file)."""
    prefix = {"pre_stats": "policy_preprocessor", "post_stats": "policy_postprocessor"}.get(target)
    file = stats_file(ckpt, prefix) if prefix else ckpt / target
    if getattr(change, "writes_file", False):
        change(file)
    elif file.suffix == ".safetensors":
        edit_tensors(file, change)
    else:
        edit_json(file, change)
    return file


@pytest.mark.parametrize("target,change,match", NEW_BROKEN)
def test_wrong_dtypes_values_devices_and_deep_json_are_refused(ckpt, target, change, match, capsys):
    file = break_checkpoint(ckpt, target, change)
    with pytest.raises(ValueError) as error:
        LatentController.from_pretrained(ckpt)
    assert file.name in str(error.value) and match in str(error.value)
    assert run_checker(ckpt) == 1
    out = capsys.readouterr().out
    assert "REFUSED" in out and match in out


def test_lerobots_path_refuses_weights_it_would_convert(ckpt):
    edit_tensors(ckpt / MODEL, as_dtype("model.latent_scale", torch.bool))
    with pytest.raises(ValueError, match=r"model.latent_scale: BOOL \(1,\), the policy's is F32 \(1,\)"):
        lerobot_load(ckpt)


def test_lerobots_path_refuses_missing_and_extra_weights(ckpt):
    def rename(tensors):
        tensors["model.decoder.9.bias"] = tensors.pop("model.decoder.4.bias")

    edit_tensors(ckpt / MODEL, rename)
    with pytest.raises(ValueError) as error:
        lerobot_load(ckpt)
    assert "model.decoder.4.bias: missing" in str(error.value)
    assert "model.decoder.9.bias: not a tensor of this policy" in str(error.value)


ALL_CASES = [("good", None, None)] + [(t, c, m) for t, c, m in BROKEN] + NEW_BROKEN


@pytest.mark.parametrize("target,change,match", ALL_CASES)
def test_the_checker_agrees_with_the_loaders(ckpt, target, change, match):
    if change is not None:
        break_checkpoint(ckpt, target, change)
    verdicts = {
        name: outcome(LOADERS[name], ckpt)[0] for name in ("checker", "controller", "load_checkpoint")
    }
    assert len(set(verdicts.values())) == 1, verdicts
    assert verdicts["checker"] == ("loaded" if change is None else "refused")


def test_a_hub_snapshot_linking_into_its_blobs_is_accepted(cae_checkpoint, tmp_path):
    """huggingface_hub stores snapshots/<rev>/<file> as links to ../../blobs/<sha>."""
    repo = tmp_path / "models--user--cae"
    snapshot, blobs = repo / "snapshots" / "abc123", repo / "blobs"
    snapshot.mkdir(parents=True)
    blobs.mkdir()
    for file in cae_checkpoint.iterdir():
        shutil.copy(file, blobs / file.name)
        (snapshot / file.name).symlink_to(f"../../blobs/{file.name}")
    assert outcome(LOADERS["checker"], snapshot)[0] == "loaded"
    assert outcome(LOADERS["lerobot"], snapshot)[0] == "loaded"
