"""The evaluation's metrics on cases with known answers."""

import numpy as np
import pytest
import torch

from lerobot_latent.evaluation import metrics
from lerobot_latent.evaluation.control import sample_pairs, shoot
from lerobot_latent.evaluation.evaluate import EvalSettings, consistency_r2, disentanglement_deg
from lerobot_latent.evaluation.tasks import TASKS, joint_error


def test_linear_fit_r2_is_one_for_a_line_and_low_for_noise():
    z = np.linspace(-1, 1, 21)
    assert metrics.linear_fit_r2(z, 3 * z - 0.5) == pytest.approx(1.0)
    noise = np.random.default_rng(0).normal(size=z.size)
    assert metrics.linear_fit_r2(z, noise) < 0.3
    assert metrics.linear_fit_r2(z, z**2) == pytest.approx(0.0, abs=1e-9)


def test_linear_fit_r2_rejects_degenerate_input():
    with pytest.raises(ValueError, match="distinct x"):
        metrics.linear_fit_r2(np.zeros(5), np.arange(5))
    with pytest.raises(ValueError, match="equally long"):
        metrics.linear_fit_r2(np.arange(5), np.arange(4))


def test_line_angle():
    assert metrics.line_angle_deg([1, 0], [0, 2]) == pytest.approx(90.0)
    assert metrics.line_angle_deg([1, 0], [-3, 0]) == pytest.approx(0.0)
    assert metrics.line_angle_deg([1, 0], [1, 1]) == pytest.approx(45.0)
    with pytest.raises(ValueError, match="zero direction"):
        metrics.line_angle_deg([0, 0], [1, 0])


def test_path_length_and_summary():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert metrics.path_length(square) == pytest.approx(3.0)
    assert metrics.summarize([1.0, 3.0]) == {"mean": 2.0, "std": 1.0, "n": 2}


class LinearDecoder(torch.nn.Module):
    """A stand-in for `LatentDecoder`: `a = z @ W` (state-independent), clamped like the real one."""

    def __init__(self, weight: np.ndarray, latent_range: float = 1.0):
        super().__init__()
        self.weight = torch.as_tensor(weight, dtype=torch.float32)
        self.latent_dim = self.weight.shape[0]
        self.latent_range = latent_range

    def forward(self, latent, state):
        return latent.clamp(-self.latent_range, self.latent_range) @ self.weight


def test_sine_consistency_is_one_for_a_decoder_that_moves_along_the_wave():
    """The ideal decoder: z times the joint velocity that moves the end effector right along the wave."""
    task = TASKS["planar_sine"]
    env = task.env_config().make_env().unwrapped
    rng = np.random.default_rng(0)
    states = np.stack([env.sample_initial_state(rng) for _ in range(30)])

    from lerobot_latent.tasks.planar import kinematics

    class AlongWave(LinearDecoder):
        def forward(self, latent, state):
            q = state.double().numpy()
            ee = kinematics.end_effector(q, env.link_length)
            tangent = env.wave.unit_tangent(env.wave.nearest_x(ee))
            velocity = kinematics.damped_least_squares(
                kinematics.jacobian(q, env.link_length), tangent[..., None], 1e-3
            )[..., 0]
            return latent * torch.as_tensor(0.3 * velocity, dtype=torch.float32)

    r2 = consistency_r2(task, env, AlongWave(np.zeros((1, 5))), states, EvalSettings())
    assert r2 > 0.999


def test_disentanglement_of_orthogonal_and_parallel_axes():
    env = TASKS["planar_circle"].env_config().make_env().unwrapped
    rng = np.random.default_rng(0)
    states = np.stack([env.sample_initial_state(rng) for _ in range(30)])
    # z1 and z2 both move only the last joint: parallel end-effector motion.
    parallel = np.zeros((2, 5))
    parallel[:, 4] = [0.2, -0.5]
    assert disentanglement_deg(env, LinearDecoder(parallel), states, EvalSettings()) == pytest.approx(
        0, abs=1e-3
    )
    # Two joints with different lever arms give motions at different angles, strictly between 0 and 90.
    mixed = np.zeros((2, 5))
    mixed[0, 4], mixed[1, 0] = 0.2, 0.2
    angle = disentanglement_deg(env, LinearDecoder(mixed), states, EvalSettings())
    assert 0 < angle <= 90


def test_shooting_reaches_a_goal_that_is_reachable_and_not_one_that_is_not():
    """With a = z·e₁ (max speed 1, dt 0.1) the first joint moves at most 0.1 per step."""
    weight = np.zeros((1, 5))
    weight[0, 0] = 1.0
    starts = torch.zeros(2, 5)
    goals = torch.zeros(2, 5)
    goals[0, 0] = 0.55  # reachable in 10 steps at |z| ≤ 1
    goals[1, 0], goals[1, 1] = 0.3, 0.4  # the second joint cannot move: the error is at least 0.4
    errors = shoot(
        LinearDecoder(weight),
        starts,
        goals,
        np.array([10, 10]),
        lambda q, g: joint_error(None, q, g),
        0.1,
        iterations=200,
    )
    assert errors[0] < 1e-3
    assert errors[1] == pytest.approx(0.4, abs=1e-3)


def test_shooting_gives_each_pair_its_own_horizon_in_the_callers_order():
    """Pairs are searched longest horizon first, the decoder only on the pairs still acting: each error
    still belongs to its own pair. At most 0.1 per step, a pair with 3 steps ends 0.25 short of 0.55."""
    weight = np.zeros((1, 5))
    weight[0, 0] = 1.0
    goals = torch.zeros(4, 5)
    goals[:, 0] = torch.tensor([0.55, 0.55, 0.2, 0.4])
    errors = shoot(
        LinearDecoder(weight),
        torch.zeros(4, 5),
        goals,
        np.array([3, 10, 3, 6]),
        lambda q, g: joint_error(None, q, g),
        0.1,
        iterations=200,
    )
    np.testing.assert_allclose(errors, [0.25, 0.0, 0.0, 0.0], atol=1e-3)


def test_sample_pairs_stay_in_one_episode_with_the_requested_gap():
    episodes = np.repeat(np.arange(4), 50)
    first, last = sample_pairs(episodes, 200, 5, 20, np.random.default_rng(0))
    assert np.all(episodes[first] == episodes[last])
    assert np.all((last - first >= 5) & (last - first <= 20))
    with pytest.raises(ValueError, match="longer than"):
        sample_pairs(np.repeat(np.arange(4), 10), 5, 5, 20, np.random.default_rng(0))
