"""Perturbed starts (`--env.start_noise`): the demonstrators still succeed from them, a seeded episode's
scene is that of the unperturbed one, and bad sizes are refused."""

import numpy as np
import pytest

from lerobot_latent.recording.episodes import episode_frames
from lerobot_latent.tasks.planar.configs import PlanarReachEnvConfig, PlanarSineEnvConfig
from lerobot_latent.tasks.robosuite.configs import RobosuiteFeedConfig

#: The sizes docs/tasks.md gives for demonstrations with coverage.
PLANAR_START_NOISE = 0.05
ROBOSUITE_START_NOISE = 0.05
#: Fresh seeds, apart from the recorder's default ones (0, 1, ...) and from the measurements' (1000, ...).
SEEDS = range(7000, 7020)


def success_rate(env_cfg) -> float:
    env, demonstrator = env_cfg.make_env(), env_cfg.make_demonstrator()
    successes = []
    for seed in SEEDS:
        info = [info for _, info in episode_frames(env, demonstrator, seed)][-1]
        successes.append(bool(info["is_success"]))
    env.close()
    return float(np.mean(successes))


@pytest.mark.parametrize("config_class", [PlanarSineEnvConfig, PlanarReachEnvConfig])
def test_planar_demonstrators_succeed_from_perturbed_starts(config_class):
    assert success_rate(config_class(start_noise=PLANAR_START_NOISE)) >= 0.95


def test_sine_start_noise_moves_the_start_off_the_wave():
    starts = {}
    for noise in (0.0, PLANAR_START_NOISE):
        env = PlanarSineEnvConfig(start_noise=noise).make_env()
        starts[noise] = [env.reset(seed=seed)[1]["task_error"] for seed in SEEDS]
    assert max(starts[0.0]) < 1e-3  # today's starts lie on the wave
    assert np.median(starts[PLANAR_START_NOISE]) > 0.02


def test_feed_demonstrator_succeeds_from_perturbed_starts():
    assert success_rate(RobosuiteFeedConfig(start_noise=ROBOSUITE_START_NOISE)) >= 0.95


def test_feed_perturbed_start_keeps_the_scene_and_is_seeded():
    def reset(noise: float, seed: int):
        env = RobosuiteFeedConfig(start_noise=noise).make_env()
        observation, info = env.reset(seed=seed)
        env.close()
        return observation, info

    home, home_info = reset(0.0, 3)
    perturbed, perturbed_info = reset(ROBOSUITE_START_NOISE, 3)
    again, _ = reset(ROBOSUITE_START_NOISE, 3)
    other, _ = reset(ROBOSUITE_START_NOISE, 4)
    offset = perturbed["agent_pos"][:7] - home["agent_pos"][:7]
    assert 0 < np.abs(offset).max() < 5 * ROBOSUITE_START_NOISE
    np.testing.assert_array_equal(perturbed["agent_pos"], again["agent_pos"])
    assert not np.allclose(perturbed["agent_pos"], other["agent_pos"])
    np.testing.assert_array_equal(perturbed_info["goal"], home_info["goal"])
    np.testing.assert_array_equal(perturbed["environment_state"][3:], home["environment_state"][3:])


@pytest.mark.parametrize("config_class", [PlanarSineEnvConfig, RobosuiteFeedConfig])
@pytest.mark.parametrize("noise", [-0.1, float("nan"), float("inf")])
def test_bad_start_noise_is_refused(config_class, noise):
    with pytest.raises(ValueError, match="--env.start_noise"):
        config_class(start_noise=noise)
