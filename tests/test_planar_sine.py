"""The Sine task: kinematics, dynamics, bad input and the demonstrator."""

import numpy as np
import pytest

from lerobot_latent.tasks.planar import kinematics
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.tasks.planar.sine import SineWave


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    q = rng.normal(size=5)
    eps = 1e-6
    numeric = np.stack(
        [
            (kinematics.end_effector(q + eps * e, 1.0) - kinematics.end_effector(q - eps * e, 1.0))
            / (2 * eps)
            for e in np.eye(5)
        ],
        axis=1,
    )
    np.testing.assert_allclose(kinematics.jacobian(q, 1.0), numeric, atol=1e-6)


def test_straight_arm_reaches_its_full_length():
    np.testing.assert_allclose(kinematics.end_effector(np.zeros(5), 0.5), [2.5, 0.0])
    np.testing.assert_allclose(
        kinematics.end_effector(np.array([np.pi / 2, 0, 0, 0, 0]), 1.0), [0, 5], atol=1e-12
    )


def test_nearest_x_recovers_points_on_the_wave():
    wave = SineWave()
    x = np.linspace(wave.x_min + 0.1, wave.x_max - 0.1, 7)
    np.testing.assert_allclose(wave.nearest_x(wave.point(x)), x, atol=1e-9)


def test_dynamics_integrate_joint_velocities():
    env = PlanarSineEnvConfig().make_env()
    obs, _ = env.reset(seed=0)
    action = np.full(5, 0.5, dtype=np.float32)
    next_obs, *_ = env.step(action)
    np.testing.assert_allclose(next_obs["agent_pos"], obs["agent_pos"] + 0.5 * 0.1, atol=1e-6)


def test_actions_are_clipped_to_the_velocity_limit():
    env = PlanarSineEnvConfig(max_joint_velocity=0.2).make_env()
    obs, _ = env.reset(seed=0)
    next_obs, *_ = env.step(np.full(5, 10.0, dtype=np.float32))
    np.testing.assert_allclose(next_obs["agent_pos"] - obs["agent_pos"], 0.2 * 0.1, atol=1e-6)


@pytest.mark.parametrize(
    "action", [np.zeros(4), np.array([0, 0, np.nan, 0, 0]), np.array([np.inf, 0, 0, 0, 0])]
)
def test_bad_actions_are_refused_and_leave_the_state_untouched(action):
    env = PlanarSineEnvConfig().make_env()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.q.astype(np.float32), obs["agent_pos"])


def test_episodes_start_on_the_wave_from_varied_postures():
    env = PlanarSineEnvConfig().make_env()
    starts = np.stack([env.reset(seed=seed)[0]["agent_pos"] for seed in range(20)])
    wave = env.unwrapped.wave
    ee = kinematics.end_effector(starts, 1.0)
    assert np.all(wave.distance(ee) < 1e-3)
    # Two starts at nearly the same place on the wave still differ in posture.
    x = wave.nearest_x(ee)
    i, j = min(((a, b) for a in range(20) for b in range(a + 1, 20)), key=lambda p: abs(x[p[0]] - x[p[1]]))
    assert np.linalg.norm(starts[i] - starts[j]) > 0.05


def test_demonstrator_moves_along_the_wave_and_stays_on_it():
    cfg = PlanarSineEnvConfig()
    env, demo = cfg.make_env(), cfg.make_demonstrator()
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        spec = demo.reset(env, obs, info, np.random.default_rng(seed))
        x0 = env.unwrapped.wave.nearest_x(kinematics.end_effector(obs["agent_pos"], 1.0))
        errors = []
        for step in range(20):
            obs, _, _, _, info = env.step(demo.act(obs))
            errors.append(info["task_error"])
            if step == 1:  # before any reversal at the wave's ends
                x1 = env.unwrapped.wave.nearest_x(kinematics.end_effector(obs["agent_pos"], 1.0))
                assert np.sign(x1 - x0) == spec.goal[0]  # moved in the demonstrated direction
        assert max(errors) < 0.01
