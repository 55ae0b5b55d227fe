"""The guard's one-episode fast path (`Guard.step_one`, `LatentController.step`): the novelty bounds that
let it skip the search are true bounds, its answers equal the batch path's, and the `end_effector`
fallback's one-row action equals the policy's batch action."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.policies.familiarity import Familiarity, calibrate
from lerobot_latent.policies.latent_action.guard import Guard
from tests.test_guard import demonstrations, guarded_checkpoint


def path_through(states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A noisy path along the demonstrations, out far beyond them and back (every α from 1 to 0)."""
    along = states[::4] + rng.normal(0, 0.02, (len(states[::4]), states.shape[1]))
    out = along[-1] + np.linspace(0, 1, 40)[:, None] * 2.0
    return np.concatenate([along, out, out[::-1], along[::-1]])


def test_bounds_hold_and_the_one_state_answers_are_the_tree_s():
    rng = np.random.default_rng(1)
    states, episodes = demonstrations(rng)
    familiarity = Familiarity(calibrate(states, episodes))
    tree = cKDTree((states - familiarity.mean) / familiarity.std)
    familiarity.nearest_one(states[0])
    for i, state in enumerate(path_through(states, rng)):
        distances, index = tree.query((state - familiarity.mean) / familiarity.std, k=familiarity.k)
        novelty = distances.mean() / familiarity.scale
        lower, upper, nearest = familiarity.bounds_one(state)
        assert lower <= novelty * (1 + 1e-12) and novelty <= upper * (1 + 1e-12)
        assert novelty <= familiarity.upper_bound_one(state) * (1 + 1e-12)
        if nearest is not None:
            np.testing.assert_array_equal(nearest, states[index[0]])
        np.testing.assert_array_equal(familiarity.nearest_state_one(state), states[index[0]])
        if i % 7 == 0:  # a fresh query now and then, as the guard makes
            one, at = familiarity.nearest_one(state)
            assert one == pytest.approx(novelty, rel=1e-12)
            np.testing.assert_array_equal(at, states[index[0]])


@pytest.mark.parametrize("guard", ["end_effector", "return"])
def test_step_one_equals_the_batch_step(tmp_path, guard):
    directory, states = guarded_checkpoint(tmp_path / guard, guard)
    policy = load_checkpoint(directory).policy
    one, batch = Guard(policy.guard_model, policy.config), Guard(policy.guard_model, policy.config)
    rng = np.random.default_rng(2)
    alphas = []
    for i, state in enumerate(path_through(states, rng)):
        stick = rng.uniform(-1, 1, 2)
        buttons = np.array([float(i % 13 == 0) - float(i % 17 == 0), float(i % 11 == 0), 0.0])
        alpha, command = one.step_one(stick, buttons, state, True)
        alpha_batch, command_batch = batch.step(stick[None], buttons[None], state[None], np.array([True]))
        assert alpha == alpha_batch[0]
        np.testing.assert_allclose(
            np.zeros_like(command_batch[0]) if command is None else command, command_batch[0], atol=1e-12
        )
        alphas.append(alpha)
    assert min(alphas) == 0.0 and max(alphas) == 1.0 and 0 < np.mean(alphas) < 1


def test_joint_action_one_equals_joint_actions(tmp_path):
    directory, states = guarded_checkpoint(tmp_path / "ee", "end_effector")
    policy = load_checkpoint(directory).policy
    one = Guard(policy.guard_model, policy.config).fallback.policy
    batch = Guard(policy.guard_model, policy.config).fallback.policy
    rng = np.random.default_rng(3)
    for i, state in enumerate(states[::3]):
        stick = rng.uniform(-1.2, 1.2, 2)
        buttons = np.array([float(i % 5 == 0) - float(i % 7 == 0), float(i % 4 == 0), np.nan])
        action = one.joint_action_one(stick, buttons, state)
        inputs = {"stick": stick[None], "buttons": np.nan_to_num(buttons)[None], "state": state[None]}
        np.testing.assert_allclose(action, batch.joint_actions(inputs, np.array([True]))[0], atol=1e-12)
        assert one.switcher.mode[0] == batch.switcher.mode[0]
