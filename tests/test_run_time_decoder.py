"""The NumPy run-time decoder (`FoldedNetwork`, `select_action`, `LatentController`, the safety step)
computes what the previous torch path computed: the same commands within float32 rounding, the same
rows zeroed, exactly the zero command at zero input, and it follows weight changes."""

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import LatentCheckpoint
from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS
from lerobot_latent.policies.latent_action.modeling_latent_action import linear_layers, normalized_zero_action
from lerobot_latent.policies.latent_action.processor_latent_action import LatentActionSafetyStep

STATE, ACTION, LATENT, BUTTONS = "observation.state", "action", "observation.latent", "observation.buttons"


def make_policy(model: str, latent_dim: int = 2, seed: int = 0, **kwargs) -> LatentActionPolicy:
    """A policy with random weights and a random stick map (calibration and rotation), in eval mode."""
    torch.manual_seed(seed)
    config = LatentActionConfig(
        model=model,
        latent_dim=latent_dim,
        input_features={STATE: PolicyFeature(type=FeatureType.STATE, shape=(5,))},
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
        **kwargs,
    )
    policy = LatentActionPolicy(config)
    with torch.no_grad():
        for layer in linear_layers(policy.model.decoder):
            layer.weight.normal_(0.0, 0.8)
        policy.model.latent_scale.uniform_(0.5, 2.0)
        angle = 0.7
        rotation = torch.tensor([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        policy.model.latent_rotation.copy_(
            rotation[:latent_dim, :latent_dim] if latent_dim == 2 else rotation[:1, :1]
        )
        policy.model.zero_action.normal_(0.0, 0.3)
        if config.gripper_action_index is not None:
            policy.model.gripper_affine.copy_(torch.tensor([2.0, -0.5]))
    return policy.eval()


def previous_select_action(
    policy: LatentActionPolicy, latent: torch.Tensor, state: torch.Tensor, gripper=None
):
    """The previous `select_action` (commit 403104f), in torch: stick map, `decode`, NaN rows."""
    invalid = ~(torch.isfinite(latent).all(-1) & torch.isfinite(state).all(-1))
    resting = (
        torch.linalg.vector_norm(latent, dim=-1, dtype=torch.float64) < policy.config.deadband
    ) & ~invalid
    action = policy.model.decode(
        policy.model.stick_to_latent(torch.nan_to_num(latent)), torch.nan_to_num(state)
    )
    index = policy.config.gripper_action_index
    if index is None:
        action[invalid | resting] = torch.nan
        return action
    action[resting] = policy.model.zero_action
    scale, offset = policy.model.gripper_affine
    action[:, index] = scale * torch.as_tensor(gripper, dtype=action.dtype) + offset
    action[invalid] = torch.nan
    return action


def inputs(rows: int, latent_dim: int, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """Stick inputs and states with every kind of row: inside and beyond the range, in the deadband,
    exactly zero, non-finite latent or state."""
    generator = torch.Generator().manual_seed(seed)
    latent = torch.empty(rows, latent_dim).uniform_(-1.6, 1.6, generator=generator)
    state = torch.randn(rows, 5, generator=generator)
    latent[0] = 0.0
    latent[1] = 0.01
    latent[2, 0] = torch.nan
    state[3, 1] = torch.inf
    latent[4, -1] = -torch.inf
    latent[5] = 1.0
    return latent, state


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("exact", [True, False])
def test_select_action_matches_the_previous_torch_path(model, exact):
    latent_dim = 1 if model == "pca" else 2
    policy = make_policy(model, latent_dim=latent_dim, exact_zero_input=exact, deadband=0.05)
    latent, state = inputs(64, latent_dim)
    new = policy.select_action({LATENT: latent, STATE: state})
    old = previous_select_action(policy, latent, state)
    assert new.dtype == old.dtype == torch.float32 and new.shape == (64, 5)
    torch.testing.assert_close(new, old, rtol=1e-5, atol=1e-5, equal_nan=True)
    # The same rows are NaN (zeroed by the safety step); zero input is exactly the zero command.
    assert torch.equal(new.isnan(), old.isnan())
    if exact:
        policy.config.deadband = 0.0
        at_zero = policy.select_action({LATENT: torch.zeros(3, latent_dim), STATE: state[:3]})
        assert torch.equal(at_zero, policy.model.zero_action.expand(3, -1))


def test_select_action_with_a_gripper_entry_matches_the_previous_path():
    policy = make_policy("cvae", gripper_action_index=4, deadband=0.05)
    latent, state = inputs(16, 2)
    buttons = torch.zeros(16, 3)
    buttons[::3, 0] = 1.0  # a close press on every third row
    new = policy.select_action({LATENT: latent, STATE: state, BUTTONS: buttons})
    gripper = np.where(buttons[:, 0].numpy() > 0.5, 1.0, 0.0)
    old = previous_select_action(policy, latent, state, gripper=gripper)
    torch.testing.assert_close(new, old, rtol=1e-5, atol=1e-5, equal_nan=True)


def test_select_action_accepts_the_same_inputs_as_before():
    """Unbatched rows, NumPy arrays, lists and float64 values: rounded to the model's float32 first."""
    policy = make_policy("cvae")
    latent, state = torch.tensor([[0.3, -0.2]]), torch.randn(1, 5)
    expected = previous_select_action(policy, latent, state.clone())
    for z, q in [
        (latent[0], state[0]),
        (latent[0].numpy(), state[0].numpy()),
        (latent[0].tolist(), state[0].tolist()),
        (latent.double(), state.double()),
    ]:
        torch.testing.assert_close(
            policy.select_action({LATENT: z, STATE: q}), expected, rtol=1e-5, atol=1e-6
        )


def test_the_kept_decoder_follows_loading_in_place_updates_and_training_mode():
    policy = make_policy("cvae")
    latent, state = torch.full((2, 2), 0.4), torch.randn(2, 5)
    before = policy.select_action({LATENT: latent, STATE: state})
    other = make_policy("cvae", seed=5)
    policy.load_state_dict(other.state_dict())
    torch.testing.assert_close(
        policy.select_action({LATENT: latent, STATE: state}),
        other.select_action({LATENT: latent, STATE: state}),
    )
    assert not torch.allclose(before, policy.select_action({LATENT: latent, STATE: state}))
    with torch.no_grad():
        policy.model.latent_scale.mul_(0.5)
    torch.testing.assert_close(
        policy.select_action({LATENT: latent, STATE: state}),
        previous_select_action(policy, latent, state),
        rtol=1e-5,
        atol=1e-5,
    )
    # Fused Adam changes weights without a version bump: in training mode nothing is kept.
    policy.train()
    optimizer = torch.optim.Adam(policy.model.decoder.parameters(), lr=0.1, fused=True)
    policy.forward({STATE: torch.randn(8, 5), ACTION: torch.randn(8, 5)})[0].backward()
    optimizer.step()
    torch.testing.assert_close(
        policy.select_action({LATENT: latent, STATE: state}),
        previous_select_action(policy, latent, state),
        rtol=1e-5,
        atol=1e-5,
    )


def previous_safety(action: torch.Tensor, low: list[float], high: list[float]) -> torch.Tensor:
    """The previous `latent_action_safety` step (commit 403104f), in torch."""
    low_t = torch.as_tensor(low, dtype=action.dtype)
    high_t = torch.as_tensor(high, dtype=action.dtype)
    finite = torch.isfinite(action).all(dim=-1, keepdim=True)
    return torch.minimum(torch.maximum(torch.where(finite, action, torch.zeros_like(action)), low_t), high_t)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_safety_step_is_bit_identical_to_the_previous_one(dtype):
    low, high = [-0.3, -1.0, 0.1, -2.0], [0.3, 1.0, 0.5, -1.5]
    step = LatentActionSafetyStep(action_min=low, action_max=high)
    action = torch.randn(32, 4, dtype=dtype) * 2
    action[3, 1], action[7, 0], action[9, 2] = torch.nan, torch.inf, -torch.inf
    for batch in (action, action[0]):
        out = step.action(batch)
        assert out.dtype == dtype and torch.equal(out, previous_safety(batch, low, high))
        assert torch.all(out >= torch.as_tensor(low, dtype=dtype)) and torch.all(
            out <= torch.as_tensor(high, dtype=dtype)
        )


def checkpoint_of(policy: LatentActionPolicy) -> LatentCheckpoint:
    ones = torch.ones(5)
    stats = {
        STATE: {"mean": 0.1 * ones, "std": 2 * ones},
        ACTION: {"mean": 0.05 * ones, "std": 0.2 * ones, "min": -ones, "max": ones},
    }
    pre, post = make_pre_post_processors(policy.config, dataset_stats=stats)
    with torch.no_grad():  # the zero command of these statistics, as a trained policy holds it
        policy.model.zero_action.copy_(normalized_zero_action(policy.config, stats))
    return LatentCheckpoint(path=Path("unsaved"), policy=policy, preprocessor=pre, postprocessor=post)


@pytest.mark.parametrize("model", ["cvae", "cae", "vae", "pca"])
def test_controller_matches_the_previous_torch_path_through_the_processors(model):
    latent_dim = 1 if model == "pca" else 2
    policy = make_policy(model, latent_dim=latent_dim, deadband=0.05)
    checkpoint = checkpoint_of(policy)
    controller = LatentController.from_checkpoint(checkpoint)
    latent, state = inputs(24, latent_dim, seed=7)
    batch = checkpoint.preprocessor({LATENT: latent, STATE: state})
    expected = checkpoint.postprocessor(previous_select_action(policy, batch[LATENT], batch[STATE])).numpy()
    got = np.stack([controller.step(z, q) for z, q in zip(latent.numpy(), state.numpy(), strict=True)])
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)
    # Zero input: exactly the zero command, whatever the state (in the deadband and without one).
    for deadband in (0.05, 0.0):
        controller.deadband = deadband
        np.testing.assert_array_equal(controller.step(np.zeros(latent_dim), state[0].numpy()), np.zeros(5))
