"""`LatentController`: the real-time decode path and its safety rules."""

import json
import shutil
import sys
import threading

import numpy as np
import pytest
import torch

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint

Q = np.array([1.2, 0.5, -0.3, -0.4, -0.6])


@pytest.fixture(scope="module")
def checkpoint(cae_checkpoint):
    return load_checkpoint(cae_checkpoint)


@pytest.fixture(scope="module")
def controller(checkpoint):
    return LatentController.from_checkpoint(checkpoint)


def test_matches_lerobot_pipeline(checkpoint, controller):
    for z in ([0.7], [-1.0], [0.3]):
        batch = checkpoint.preprocessor(
            {"observation.state": torch.tensor(Q, dtype=torch.float32), "observation.latent": torch.tensor(z)}
        )
        expected = checkpoint.postprocessor(checkpoint.policy.select_action(batch))[0].numpy()
        np.testing.assert_allclose(controller.step(np.array(z), Q), expected, atol=1e-5)


@pytest.mark.parametrize("model", ["ae", "cae"])
def test_zero_input_gives_the_stop_command_without_a_deadband(sine_dataset, model):
    """`exact_zero_input` on the fast path: with the deadband off, z = 0 still decodes to the zero command
    (the state-blind decoder through its folded bias, the conditional one through its paired pass), and
    the controller agrees with the LeRobot pipeline near zero."""
    from lerobot_latent.policies.latent_action import LatentActionConfig
    from lerobot_latent.training.trainer import train_latent_policy

    result = train_latent_policy(
        LatentActionConfig(model=model, deadband=0.0), sine_dataset, steps=50, batch_size=64, progress=False
    )
    fast = LatentController.from_checkpoint(result)
    stop = np.clip(np.zeros(5), fast.action_min, fast.action_max)  # the zero command, within the limits
    np.testing.assert_allclose(fast.step(np.zeros(1), Q), stop, atol=1e-12)
    for z in ([1e-3], [-0.02], [0.6]):
        batch = result.preprocessor(
            {"observation.state": torch.tensor(Q, dtype=torch.float32), "observation.latent": torch.tensor(z)}
        )
        expected = result.postprocessor(result.policy.select_action(batch))[0].numpy()
        np.testing.assert_allclose(fast.step(np.array(z), Q), expected, atol=1e-5)


def test_deadband_gives_zero(controller):
    assert controller.deadband > 0
    np.testing.assert_array_equal(controller.step(np.array([controller.deadband / 2]), Q), np.zeros(5))
    assert np.any(controller.step(np.array([0.5]), Q) != 0)


@pytest.mark.parametrize(
    "z,q", [([np.nan], Q), ([np.inf], Q), ([0.5], np.r_[Q[:4], np.nan]), ([0.5], Q * np.inf)]
)
def test_non_finite_input_gives_zero(controller, z, q):
    np.testing.assert_array_equal(controller.step(np.array(z), np.asarray(q)), np.zeros(5))


def test_latent_is_clipped_to_its_range(controller):
    np.testing.assert_array_equal(controller.step(np.array([40.0]), Q), controller.step(np.array([1.0]), Q))


def test_output_respects_joint_velocity_limits(checkpoint):
    safety = checkpoint.postprocessor.steps[1]
    tight = LatentController.from_checkpoint(checkpoint)
    tight.action_min, tight.action_max = np.full(5, -1e-3), np.full(5, 1e-3)
    for z in np.linspace(-1, 1, 11):
        command = tight.step(np.array([z]), Q)
        assert np.all(np.abs(command) <= 1e-3)
    assert len(safety.action_max) == 5


@pytest.mark.parametrize("z,q,match", [(np.zeros(2), Q, "z must have shape"), (np.zeros(1), Q[:3], "q must")])
def test_wrong_sizes_raise(controller, z, q, match):
    with pytest.raises(ValueError, match=match):
        controller.step(z, q)


@pytest.mark.parametrize("name", ["z", "q"])
def test_a_tensor_that_requires_grad_is_refused_naming_the_fix(controller, name):
    inputs = {"z": torch.zeros(1), "q": torch.as_tensor(Q)}
    inputs[name] = inputs[name].clone().requires_grad_()
    with pytest.raises(TypeError, match=rf"{name} is a torch tensor that requires grad.*{name}\.detach\(\)"):
        controller.step(inputs["z"], inputs["q"])
    np.testing.assert_array_equal(
        controller.step(inputs["z"].detach(), inputs["q"].detach()), controller.step(np.zeros(1), Q)
    )


def test_axis_transform_flips_the_joystick(checkpoint, controller):
    flipped = LatentController.from_checkpoint(checkpoint, axis_transform=-np.eye(1))
    np.testing.assert_allclose(flipped.step(np.array([0.6]), Q), controller.step(np.array([-0.6]), Q))


def test_from_pretrained_refuses_other_checkpoints(tmp_path):
    with pytest.raises(ValueError, match="no config.json"):
        LatentController.from_pretrained(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"type": "act"}))
    with pytest.raises(ValueError, match="not a latent_action checkpoint"):
        LatentController.from_pretrained(tmp_path)
    with pytest.raises(FileNotFoundError):
        LatentController.from_pretrained(tmp_path / "missing")


def test_from_pretrained_loads_a_checkpoint_folder(cae_checkpoint):
    controller = LatentController.from_pretrained(cae_checkpoint)
    assert controller.step(np.array([0.5]), Q).shape == (5,)


def test_threads_sharing_one_controller_get_their_own_commands(controller):
    """A joystick thread and a control thread share a controller; no call sees the other's buffers."""
    inputs = [(np.array([0.7]), Q), (np.array([-0.7]), Q + 0.3)]
    expected = [controller.step(z, q) for z, q in inputs]
    wrong = [0, 0]
    start = threading.Barrier(2)

    def run(i: int) -> None:
        z, q = inputs[i]
        start.wait()
        for _ in range(4000):
            if not np.array_equal(controller.step(z, q), expected[i]):
                wrong[i] += 1

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible, to expose shared state
    try:
        threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)
    assert wrong == [0, 0]


@pytest.mark.parametrize(
    "z,match",
    [
        ("0.5", "text"),
        (["0.5"], "text"),
        ({"x": 0.5}, "Python objects"),
        ([True], "booleans"),
        (np.array([0.5 + 1j]), "complex numbers"),
        (np.ma.masked_array([0.5], mask=[True]), "masked array"),
        ([[0.5], [0.1, 0.2]], "vector of real numbers"),
    ],
)
def test_non_numeric_input_is_refused_clearly(controller, z, match):
    with pytest.raises(TypeError, match=match) as error:
        controller.step(z, Q)
    assert str(error.value).startswith("z must be a vector of real numbers")
    with pytest.raises(TypeError, match=match):
        controller.step(np.array([0.5]), z)


def test_lists_float32_and_int_inputs_are_accepted(controller):
    expected = controller.step(np.array([1.0]), Q)
    np.testing.assert_allclose(controller.step([1], Q.tolist()), expected)
    np.testing.assert_allclose(controller.step(np.float32([1.0]), Q.astype(np.float32)), expected, atol=1e-5)
    np.testing.assert_allclose(controller.step(torch.tensor([1.0]), torch.tensor(Q)), expected, atol=1e-6)


def test_lerobot_path_and_controller_give_the_same_command(checkpoint, controller):
    """select_action + processors and LatentController agree, including around the deadband."""
    d = controller.deadband
    latents = [0.0, 0.98 * d, -0.98 * d, 1.02 * d, -1.02 * d, 0.4, -0.8, 3.0]
    states = [Q, Q + 0.2]
    for q in states:
        z = torch.tensor([[value] for value in latents], dtype=torch.float32)
        batch = checkpoint.preprocessor(
            {
                "observation.state": torch.tensor(np.tile(q, (len(latents), 1)), dtype=torch.float32),
                "observation.latent": z,
            }
        )
        lerobot = checkpoint.postprocessor(checkpoint.policy.select_action(batch)).numpy()
        ours = np.stack([controller.step(np.array([value]), q) for value in latents])
        np.testing.assert_allclose(lerobot, ours, atol=1e-5)
        assert np.all(ours[:3] == 0) and np.all(lerobot[:3] == 0)
        assert np.all(np.abs(ours[3:]).sum(-1) > 0)


@pytest.fixture(scope="module")
def gripper_checkpoint(tmp_path_factory, sine_dataset):
    """A briefly trained cAE whose last action entry (a Sine joint, standing in for a gripper) is driven
    by the gripper button."""
    from lerobot.configs.default import DatasetConfig

    from lerobot_latent.policies.latent_action import LatentActionConfig
    from lerobot_latent.training.train import FastTrainConfig, save_run
    from lerobot_latent.training.trainer import train_latent_policy

    config = LatentActionConfig(model="cae", gripper_action_index=4)
    result = train_latent_policy(config, sine_dataset, steps=50, batch_size=128, progress=False)
    run_dir = tmp_path_factory.mktemp("runs") / "cae_gripper"
    cfg = FastTrainConfig(dataset=DatasetConfig(repo_id="local/planar_sine"), policy=result.policy.config)
    return load_checkpoint(save_run(result, run_dir, cfg))


def test_gripper_button_holds_its_entry_on_both_paths(gripper_checkpoint):
    """The button's last press sets the gripper entry (within its limits), in and out of the deadband,
    identically through select_action and LatentController; other entries are the decoder's."""
    from lerobot_latent.foundations.operator_input import latch_gripper

    checkpoint = gripper_checkpoint
    policy = checkpoint.policy
    controller = LatentController.from_checkpoint(checkpoint)
    assert controller.gripper_index == 4
    low, high = controller.action_min, controller.action_max
    d = controller.deadband
    latents = [0.5, 0.0, 0.5 * d, -0.7, 0.9, 0.0, 0.3, np.nan]
    buttons = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, np.nan, 1.0]
    policy.reset()
    state, expected_states = 0.0, []
    for z, button in zip(latents, buttons, strict=True):
        batch = checkpoint.preprocessor(
            {
                "observation.state": torch.tensor(Q[None], dtype=torch.float32),
                "observation.latent": torch.tensor([[z]], dtype=torch.float32),
                "observation.buttons": torch.tensor([[button, 0.0, 0.0]], dtype=torch.float32),
            }
        )
        lerobot = checkpoint.postprocessor(policy.select_action(batch))[0].numpy()
        state = float(latch_gripper(button, state))
        expected_states.append(state)
        ours = controller.step(np.array([z]), Q, gripper=state)
        np.testing.assert_allclose(lerobot, ours, atol=1e-5)
        assert np.all(np.isfinite(ours)) and np.all(ours >= low - 1e-9) and np.all(ours <= high + 1e-9)
        if np.isfinite(z):
            assert ours[4] == pytest.approx(np.clip(state, low[4], high[4]))
        else:
            assert np.all(ours == 0)  # a non-finite stick: no command at all
    assert expected_states == [0.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, 1.0]
    # in the deadband the arm rests but the gripper entry holds the closed state
    resting = controller.step(np.array([0.5 * d]), Q, gripper=1.0)
    assert np.all(resting[:4] == np.clip(0.0, low[:4], high[:4])) and resting[4] == min(1.0, high[4])
    # without a state the decoder decides; reset() clears the policy's latch
    free = controller.step(np.array([0.5]), Q)
    assert free[4] != resting[4]
    policy.reset()
    assert policy._gripper_state is None
    with pytest.raises(ValueError, match="gripper"):
        controller.step(np.array([0.5]), Q, gripper=np.nan)


def test_gripper_action_index_is_checked(gripper_checkpoint):
    from lerobot_latent.policies.latent_action import LatentActionConfig

    config = LatentActionConfig(
        gripper_action_index=5,
        **{k: getattr(gripper_checkpoint.policy.config, k) for k in ("input_features", "output_features")},
    )
    with pytest.raises(ValueError, match="gripper_action_index"):
        config.validate_features()


def test_a_checkpoint_saved_before_exact_zero_input_decodes_with_its_network(cae_checkpoint, tmp_path):
    """config.json without `exact_zero_input` (saved by an earlier version): both paths use f itself."""
    old = shutil.copytree(cae_checkpoint, tmp_path / "old")
    config = json.loads((old / "config.json").read_text())
    del config["exact_zero_input"]
    (old / "config.json").write_text(json.dumps(config))
    assert load_checkpoint(cae_checkpoint).policy.config.exact_zero_input
    checkpoint = load_checkpoint(old)
    assert not checkpoint.policy.config.exact_zero_input
    fast = LatentController.from_checkpoint(checkpoint)
    batch = checkpoint.preprocessor(
        {"observation.state": torch.tensor(Q, dtype=torch.float32), "observation.latent": torch.tensor([0.3])}
    )
    expected = checkpoint.postprocessor(checkpoint.policy.select_action(batch))[0].numpy()
    np.testing.assert_allclose(fast.step(np.array([0.3]), Q), expected, atol=1e-5)
    fast.deadband = 0.0
    assert np.abs(fast.step(np.zeros(1), Q)).max() > 1e-6  # f(0, q): not the stop command by construction
