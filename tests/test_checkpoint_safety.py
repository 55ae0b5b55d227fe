"""Loading checkpoints safely: the processor-step allowlist, refused numbers, and the check CLI."""

import json
import shutil
import subprocess
import sys
from unittest import mock

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint

PRE, POST = "policy_preprocessor.json", "policy_postprocessor.json"
Q = np.array([1.2, 0.5, -0.3, -0.4, -0.6])


@pytest.fixture
def ckpt(cae_checkpoint, tmp_path):
    """A private copy of the session's cAE checkpoint, to break."""
    return shutil.copytree(cae_checkpoint, tmp_path / "pretrained_model")


def edit_json(file, change):
    data = json.loads(file.read_text())
    change(data)
    file.write_text(json.dumps(data))


def edit_tensors(file, change):
    tensors = load_file(file)
    change(tensors)
    save_file(tensors, file)


def stats_file(ckpt, prefix):
    return next(ckpt.glob(f"{prefix}_step_*normalizer_processor.safetensors"))


def safety_config(data):
    return next(s for s in data["steps"] if s.get("registry_name") == "latent_action_safety")["config"]


@pytest.mark.parametrize("filename", [PRE, POST])
@pytest.mark.parametrize("load", [LatentController.from_pretrained, load_checkpoint])
def test_a_step_naming_a_class_is_refused_before_it_runs(ckpt, tmp_path, filename, load):
    marker = tmp_path / "pwned"
    evil = {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}}
    edit_json(ckpt / filename, lambda data: data["steps"].insert(0, evil))
    with pytest.raises(ValueError) as error:
        load(ckpt)
    message = str(error.value)
    assert filename in message and "step 0" in message and "subprocess.Popen" in message
    assert "never imported" in message
    assert not marker.exists()


def test_an_unknown_registered_step_is_refused(ckpt):
    step = {"registry_name": "to_batch_processor_action", "config": {}}
    edit_json(ckpt / PRE, lambda data: data["steps"].append(step))
    with pytest.raises(ValueError, match=r"policy_preprocessor.json: step 5 \('to_batch_processor_action'\)"):
        LatentController.from_pretrained(ckpt)


def test_a_state_file_outside_the_folder_is_refused(ckpt):
    def escape(data):
        data["steps"][0]["state_file"] = "../../elsewhere.safetensors"

    edit_json(ckpt / POST, escape)
    with pytest.raises(ValueError, match="state_file '../../elsewhere.safetensors'"):
        load_checkpoint(ckpt)


def set_bias_inf(tensors):
    tensors["model.decoder.4.bias"][2] = float("inf")


def set_std_nan(tensors):
    tensors["observation.state.std"][1] = float("nan")


def setter(key, value):
    def change(data):
        data[key] = value

    return change


def safety_setter(key, value):
    return lambda data: safety_config(data).__setitem__(key, value)


def drop_safety(data):
    data["steps"] = [s for s in data["steps"] if s.get("registry_name") != "latent_action_safety"]


BROKEN = [
    ("model.safetensors", set_bias_inf, "model.decoder.4.bias: 1 non-finite"),
    ("pre_stats", set_std_nan, "observation.state.std: 1 non-finite"),
    (POST, safety_setter("action_max", [0.1, 0.1, float("nan"), 0.1, 0.1]), "action_max: non-finite"),
    (POST, safety_setter("action_min", [0.5] * 5), "action_min > action_max at dimensions [0, 1, 2, 3, 4]"),
    (POST, safety_setter("action_max", [0.1] * 4), "action_max: needs 5 values"),
    (POST, drop_safety, "no 'latent_action_safety' step"),
    (POST, lambda data: data["steps"][0]["config"].update(stats={}), "unnormalizer_processor.stats"),
    ("config.json", setter("latent_range", float("inf")), "latent_range must be a finite positive"),
    ("config.json", setter("deadband", float("nan")), "deadband must be a finite non-negative"),
    ("config.json", setter("deadband", -0.1), "deadband must be a finite non-negative"),
    ("config.json", setter("model", "foo"), "must be one of"),
    ("config.json", setter("latent_dim", 0), "latent_dim and --policy.hidden_dim must be positive"),
    ("config.json", setter("action_max", [0.1, float("inf")] + [0.1] * 3), "action_max must be finite"),
]


@pytest.mark.parametrize("target,change,match", BROKEN)
def test_a_broken_checkpoint_is_refused_naming_file_and_field(ckpt, target, change, match):
    file = stats_file(ckpt, "policy_preprocessor") if target == "pre_stats" else ckpt / target
    (edit_tensors if file.suffix == ".safetensors" else edit_json)(file, change)
    with pytest.raises(ValueError) as error:
        LatentController.from_pretrained(ckpt)
    message = str(error.value)
    assert file.name in message and match in message
    assert "Couldn't instantiate" not in message


def test_controller_command_is_finite_and_in_limits_when_the_decoder_overflows():
    # Finite parameters whose folded last layer overflows to inf: a full-speed command before the fix.
    hidden = (np.ones((3, 2)), np.zeros(3))
    last = (np.ones((2, 3)), np.array([1e300, 0.0]))
    with np.errstate(over="ignore"):
        controller = LatentController(
            weights=[hidden, last],
            latent_dim=1,
            state_dim=1,
            conditional=True,
            state_scale=np.ones(1),
            state_offset=np.zeros(1),
            action_scale=np.array([1e10, 1.0]),
            action_offset=np.zeros(2),
            action_min=np.full(2, -0.5),
            action_max=np.full(2, 0.5),
        )
    for z in (0.3, -1.0, 0.9):
        np.testing.assert_array_equal(controller.step(np.array([z]), np.zeros(1)), np.zeros(2))


def test_lerobot_path_command_is_finite_and_in_limits_with_an_inf_bias(cae_checkpoint):
    checkpoint = load_checkpoint(cae_checkpoint)
    safety = checkpoint.postprocessor.steps[1]
    layers = [m for m in checkpoint.policy.model.decoder if isinstance(m, torch.nn.Linear)]
    layers[-1].bias.data[2] = float("inf")
    for z in ([0.5], [-1.0], [0.2]):
        batch = checkpoint.preprocessor(
            {"observation.state": torch.tensor(Q, dtype=torch.float32), "observation.latent": torch.tensor(z)}
        )
        action = checkpoint.postprocessor(checkpoint.policy.select_action(batch))[0].numpy()
        assert np.all(np.isfinite(action)) and np.all(action <= np.asarray(safety.action_max))
        assert np.all(action >= np.asarray(safety.action_min))


def test_controller_refuses_non_finite_parameters(cae_checkpoint):
    checkpoint = load_checkpoint(cae_checkpoint)
    checkpoint.policy.model.decoder[0].weight.data[0, 0] = float("nan")
    with pytest.raises(ValueError, match="decoder layer 0 weight"):
        LatentController.from_checkpoint(checkpoint)


@pytest.mark.parametrize(
    "limits,match",
    [
        (([0.0] * 5, [1.0] * 4), "5 action_min and 4 action_max"),
        (([0.0] * 5, [float("inf")] * 5), "finite"),
        (([1.0] * 5, [0.0] * 5), "action_min > action_max"),
    ],
)
def test_safety_step_refuses_bad_limits(limits, match):
    from lerobot_latent.policies.latent_action.processor_latent_action import LatentActionSafetyStep

    with pytest.raises(ValueError, match=match):
        LatentActionSafetyStep(action_min=limits[0], action_max=limits[1])


def run_check(args, capsys):
    """`lerobot-latent-check-checkpoint ARGS` in this process: (exit status, printed text)."""
    from lerobot_latent.checkpoints import check

    argv = ["lerobot-latent-check-checkpoint", *args]
    with mock.patch.object(sys, "argv", argv), pytest.raises(SystemExit) as status:
        check.main()
    return status.value.code, capsys.readouterr().out


def test_check_cli_accepts_a_good_checkpoint_and_lists_every_problem(ckpt, capsys):
    code, out = run_check([f"--path={ckpt}"], capsys)
    assert code == 0 and out.startswith("OK"), out
    edit_tensors(ckpt / "model.safetensors", set_bias_inf)
    edit_json(ckpt / POST, safety_setter("action_min", [0.5] * 5))
    code, out = run_check([str(ckpt)], capsys)
    assert code == 1 and "REFUSED" in out and "2 problem(s)" in out
    assert "model.decoder.4.bias" in out and "action_min > action_max" in out


def test_check_cli_never_imports_a_named_class(ckpt, tmp_path):
    marker = tmp_path / "pwned"
    evil = {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}}
    edit_json(ckpt / POST, lambda data: data["steps"].append(evil))
    check = [sys.executable, "-m", "lerobot_latent.checkpoints.check", f"--path={ckpt}"]
    result = subprocess.run(check, capture_output=True, text=True)
    assert result.returncode == 1 and "subprocess.Popen" in result.stdout and not marker.exists()


def test_interfaces_can_allow_their_own_steps():
    from lerobot_latent.checkpoints import ALLOWED_PROCESSOR_STEPS, allow_processor_step
    from lerobot_latent.foundations.processor_allowlist import processor_problems

    pipeline = {"steps": [{"registry_name": "test_only_step", "config": {}}]}
    assert processor_problems(pipeline)
    allow_processor_step("test_only_step", "tests.test_checkpoint_safety")
    try:
        assert processor_problems(pipeline) == []
        with pytest.raises(ValueError, match="already allowed"):
            allow_processor_step("test_only_step", "elsewhere")
    finally:
        del ALLOWED_PROCESSOR_STEPS["test_only_step"]


def test_lerobots_own_loading_order_stops_at_the_policy(ckpt, tmp_path):
    """lerobot-eval / lerobot-record build the policy (our from_pretrained) before the processors."""
    from lerobot.policies.factory import get_policy_class

    marker = tmp_path / "pwned"
    evil = {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}}
    edit_json(ckpt / POST, lambda data: data["steps"].append(evil))
    with pytest.raises(ValueError, match="subprocess.Popen"):
        get_policy_class("latent_action").from_pretrained(ckpt)
    assert not marker.exists()
