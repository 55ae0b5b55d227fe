"""Joystick-ready latents: zero input stops, full deflection covers the demonstrations, proportional
in between, for every model alike; and the measures of `lerobot_latent.evaluation.joystick`."""

import numpy as np
import pytest
import torch
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.evaluation.joystick import (
    moving_frames,
    proportionality,
    reachable_fraction,
    stick_tool_speed,
    zero_input_measures,
    zero_input_ratio,
    zero_input_speeds,
)
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.training.data import load_columns
from lerobot_latent.training.trainer import train_latent_policy

MAX_JOINT_VELOCITY = 1.0


@pytest.fixture(scope="module")
def columns(sine_dataset):
    return load_columns(sine_dataset, [OBS_STATE, ACTION])


def _train(sine_dataset, model: str, **kwargs):
    config = LatentActionConfig(model=model, **kwargs)
    return train_latent_policy(config, sine_dataset, steps=600, batch_size=256, progress=False)


@pytest.mark.parametrize("model", ["pca", "ae", "cvae"])
def test_zero_input_stops_and_full_deflection_covers_the_demonstrations(sine_dataset, columns, model):
    result = _train(sine_dataset, model)
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, MAX_JOINT_VELOCITY)
    states, actions = columns[OBS_STATE].double().numpy(), columns[ACTION].double().numpy()
    assert zero_input_ratio(decoder, states[::10], actions) < 0.05
    normalized = result.preprocessor({OBS_STATE: columns[OBS_STATE], ACTION: columns[ACTION]})
    # Calibrated on the training episodes at the maximum: every training demonstration is reachable.
    assert reachable_fraction(result.policy, normalized[OBS_STATE], normalized[ACTION]) > 0.97


def test_without_the_proportional_term_zero_input_moves_the_arm(sine_dataset, columns):
    """The paper's loss and decoder: demonstrations never stand still, so nothing ties z = 0 to "stop"."""
    result = _train(sine_dataset, "cvae", proportional_weight=0.0, exact_zero_input=False)
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, MAX_JOINT_VELOCITY)
    states, actions = columns[OBS_STATE].double().numpy(), columns[ACTION].double().numpy()
    assert zero_input_ratio(decoder, states[::10], actions) > 0.1


def test_closed_form_pca_decodes_zero_to_the_zero_command(sine_dataset, columns):
    result = _train(sine_dataset, "pca")
    batch = result.preprocessor({OBS_STATE: columns[OBS_STATE][:5], "observation.latent": torch.zeros(5, 1)})
    action = result.postprocessor(result.policy.select_action(batch))
    torch.testing.assert_close(action, torch.zeros_like(action), atol=1e-5, rtol=0)


def test_stick_map_inverts_and_both_paths_apply_calibration_and_alignment(cae_checkpoint):
    checkpoint = load_checkpoint(cae_checkpoint)
    model = checkpoint.policy.model
    stick = torch.tensor([[0.3], [-0.8]])
    torch.testing.assert_close(model.latent_to_stick(model.stick_to_latent(stick)), stick)
    # A flipped alignment and a halved calibration change both paths the same way.
    model.latent_rotation.fill_(-1.0)
    model.latent_scale.mul_(0.5)
    controller = LatentController.from_checkpoint(checkpoint)
    q = np.array([1.2, 0.5, -0.3, -0.4, -0.6])
    for z in (0.7, -0.4):
        batch = checkpoint.preprocessor(
            {OBS_STATE: torch.tensor(q, dtype=torch.float32), "observation.latent": torch.tensor([z])}
        )
        expected = checkpoint.postprocessor(checkpoint.policy.select_action(batch))[0].numpy()
        np.testing.assert_allclose(controller.step(np.array([z]), q), expected, atol=1e-5)
        assert np.any(np.abs(expected) > 0)


class _Line(torch.nn.Module):
    """`a = f(z)` on the first joint, state-independent."""

    def __init__(self, f):
        super().__init__()
        self.f, self.latent_dim = f, 1

    def forward(self, latent, state):
        out = torch.zeros(len(latent), state.shape[-1])
        out[:, 0] = self.f(latent[:, 0])
        return out


def _progress(decoder):
    return lambda states, z: decoder(torch.as_tensor(z), torch.as_tensor(states))[:, 0].numpy()


def test_proportionality_measures_a_line_and_a_jump():
    states = np.zeros((4, 5))
    linear = proportionality(_Line(lambda z: 0.5 * z), states, _progress(_Line(lambda z: 0.5 * z)))
    assert linear == pytest.approx({"monotone_fraction": 1.0, "max_step_ratio": 1.0, "zero_slope_ratio": 1.0})

    def jump(z):
        return torch.sign(z) * (0.2 + 0.1 * z.abs())

    jumpy = proportionality(_Line(jump), states, _progress(_Line(jump)))
    assert jumpy["monotone_fraction"] == 1.0
    assert jumpy["max_step_ratio"] > 2 and jumpy["zero_slope_ratio"] > 2

    def fold(z):
        return z.abs()

    assert proportionality(_Line(fold), states, _progress(_Line(fold)))["monotone_fraction"] == 0.0


def test_zero_input_ratio_is_relative_to_the_median_demonstrated_action():
    decoder = _Line(lambda z: z + 0.1)
    actions = np.zeros((3, 5))
    actions[:, 0] = [0.1, 0.2, 0.4]
    assert zero_input_ratio(decoder, np.zeros((2, 5)), actions) == pytest.approx(0.5)


def test_zero_input_ratio_measures_from_the_stop_command():
    """A gripper entry held at +1 is part of "stop": only the other entries count as motion."""
    decoder = _Line(lambda z: z + 0.1)
    actions = np.zeros((3, 5))
    actions[:, 0], actions[:, 4] = [0.1, 0.2, 0.4], 1.0
    stop = np.array([0.0, 0.0, 0.0, 0.0, 1.0])

    class WithGripper(_Line):
        def forward(self, latent, state):
            out = super().forward(latent, state)
            out[:, 4] = 1.0
            return out

    assert zero_input_ratio(WithGripper(lambda z: z + 0.1), np.zeros((2, 5)), actions, stop) == pytest.approx(
        0.5
    )
    assert zero_input_ratio(decoder, np.zeros((2, 5)), actions) == pytest.approx(
        0.1 / np.median([1.005, 1.02, 1.077]), rel=1e-2
    )


def test_moving_ratio_ignores_the_frames_that_hold_still():
    """Half the demonstrations hold still: the median over all frames is ~0 and the old ratio huge; the
    moving frames' median is the motion's scale."""
    decoder = _Line(lambda z: z + 0.01)
    actions = np.zeros((7, 5))
    actions[:3, 0] = [0.1, 0.2, 0.4]
    actions[3:, 0] = [0.0, 0.001, 0.002, 0.002]  # below 5% of the fastest (0.02): holding still
    stop = np.zeros(5)
    np.testing.assert_array_equal(moving_frames(actions, stop), [True] * 3 + [False] * 4)
    assert zero_input_ratio(decoder, np.zeros((2, 5)), actions, stop) == pytest.approx(0.01 / 0.002)
    assert zero_input_ratio(decoder, np.zeros((2, 5)), actions, stop, moving_only=True) == pytest.approx(0.05)
    # Without still frames both normalizations agree.
    assert zero_input_ratio(decoder, np.zeros((2, 5)), actions[:3], stop) == pytest.approx(
        zero_input_ratio(decoder, np.zeros((2, 5)), actions[:3], stop, moving_only=True)
    )


def test_zero_input_speeds_follow_the_arm_kinematics():
    """φ(0, s) turns the first joint at 0.1 rad/s: the tip moves at 0.1 rad/s × its distance from the
    base; a demonstration at 1 rad/s on the same joint moves it ten times as fast."""
    env = PlanarSineEnvConfig().make_env().unwrapped
    states = np.array([[0.3, 0.2, -0.1, 0.4, 0.1], [1.0, -0.5, -0.5, 0.2, 0.0]])
    actions = np.zeros((2, 5))
    actions[:, 0] = 1.0
    speeds = zero_input_speeds(_Line(lambda z: z + 0.1), env, states, actions, np.zeros(5), env.dt)
    reach = np.linalg.norm(env.end_effectors(states)[:, 0], axis=-1)
    assert speeds["zero_joint_speed"] == pytest.approx(0.1)
    assert speeds["moving_joint_speed"] == pytest.approx(1.0)
    assert speeds["zero_tool_speed"] == pytest.approx(0.1 * reach.mean(), rel=1e-3)
    assert speeds["moving_tool_speed"] == pytest.approx(np.median(reach), rel=0.05)
    assert speeds["zero_tool_speed_ratio"] == pytest.approx(
        speeds["zero_tool_speed"] / speeds["moving_tool_speed"]
    )
    still = zero_input_speeds(_Line(lambda z: z), env, states, actions, np.zeros(5), env.dt)
    assert still["zero_tool_speed"] == 0.0 and still["zero_joint_speed"] == 0.0


def test_stick_tool_speed_is_a_tenth_at_a_tenth_of_the_stick_for_a_line_only():
    """A proportional decoder moves the tip at 0.1 deflection a tenth as fast as at full deflection; one
    that jumps to half speed just outside zero moves it half as fast."""
    env = PlanarSineEnvConfig().make_env().unwrapped
    states = np.array([[0.3, 0.2, -0.1, 0.4, 0.1], [1.0, -0.5, -0.5, 0.2, 0.0]])

    def speed(f, deflection):
        return stick_tool_speed(_Line(f), env, states, deflection, env.dt)

    assert speed(lambda z: z, 0.1) == pytest.approx(0.1 * speed(lambda z: z, 1.0), rel=1e-3)
    jump = lambda z: torch.sign(z) * (0.5 + 0.5 * z.abs())  # noqa: E731
    assert speed(jump, 0.1) == pytest.approx(0.55 * speed(jump, 1.0), rel=1e-3)


def test_zero_input_measures_of_a_trained_model(sine_dataset, columns):
    """The reported set, on a trained cVAE: Sine never holds still, so the two ratios agree, and zero
    input keeps the tip far slower than the demonstrations."""
    result = _train(sine_dataset, "cvae")
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, MAX_JOINT_VELOCITY)
    env = PlanarSineEnvConfig().make_env().unwrapped
    states, actions = columns[OBS_STATE].double().numpy()[::10], columns[ACTION].double().numpy()[::10]
    measures = zero_input_measures(decoder, env, states, actions)
    assert measures["moving_fraction"] == 1.0
    assert measures["zero_input_moving_ratio"] == pytest.approx(measures["zero_input_ratio"])
    assert measures["zero_tool_speed_ratio"] < 0.05
    assert 0 < measures["moving_tool_speed"] < 1.0
