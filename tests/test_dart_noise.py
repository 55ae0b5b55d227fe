"""DART-style noise injection in the recorder (`--dataset.dart_noise`): the env executes the noisy action,
the dataset keeps the demonstrator's correction; bad values and tasks without velocities are refused."""

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent.recording.episodes import DartNoise, episode_frames
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.tasks.planar.configs import PlanarReachEnvConfig
from lerobot_latent.tasks.planar.reach import ReachDemonstrator
from lerobot_latent.tasks.robosuite.configs import RobosuiteFeedConfig


class Logged:
    """A demonstrator that logs what its `act` returns, and an env that logs what it executes."""

    def __init__(self, env_cfg):
        self.env = env_cfg.make_env()
        self.demonstrator = env_cfg.make_demonstrator()
        self.acted, self.executed = [], []
        self.act, self.step = self.demonstrator.act, self.env.step
        self.demonstrator.act, self.env.step = self.logged_act, self.logged_step

    def logged_act(self, observation):
        self.acted.append(np.array(self.act(observation)))
        return self.acted[-1]

    def logged_step(self, action):
        self.executed.append(np.array(action))
        return self.step(action)

    def rollout(self, seed: int, dart: DartNoise | None) -> np.ndarray:
        frames = [frame[ACTION] for frame, _ in episode_frames(self.env, self.demonstrator, seed, dart=dart)]
        self.env.close()
        return np.array(frames)


def test_planar_label_is_the_demonstrators_correction():
    env_cfg = PlanarReachEnvConfig()
    logged = Logged(env_cfg)
    recorded = logged.rollout(seed=11, dart=DartNoise.of(env_cfg, 0.1))
    acted, executed = np.array(logged.acted), np.array(logged.executed)
    np.testing.assert_array_equal(recorded, acted)
    assert np.all(np.abs(executed - acted) > 0) and np.abs(executed - acted).std() > 0.05
    assert np.all(np.abs(executed) <= env_cfg.max_joint_velocity)
    # The noise took the arm elsewhere than the noise-free rollout, and the demonstrator corrected from there.
    noise_free = Logged(env_cfg)
    assert not np.allclose(noise_free.rollout(seed=11, dart=None), recorded)


def test_robosuite_noise_is_on_the_joint_velocities_only():
    env_cfg = RobosuiteFeedConfig(episode_length=20)
    logged = Logged(env_cfg)
    recorded = logged.rollout(seed=5, dart=DartNoise.of(env_cfg, 0.1))
    acted, executed = np.array(logged.acted), np.array(logged.executed)
    np.testing.assert_array_equal(recorded, acted)
    assert np.all(executed[:, :7] != acted[:, :7])
    np.testing.assert_array_equal(executed[:, 7], acted[:, 7])  # the gripper button is executed as given


def test_noise_is_seeded_per_episode_and_clipped():
    dart = DartNoise(0.5, (0, 1))
    space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    action = np.array([0.9, 0.0, 0.3], dtype=np.float32)
    first = [dart.executed(action, rng, space) for rng in [dart.generator(3)] for _ in range(50)]
    again = [dart.executed(action, rng, space) for rng in [dart.generator(3)] for _ in range(50)]
    other = [dart.executed(action, rng, space) for rng in [dart.generator(4)] for _ in range(50)]
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    first = np.array(first)
    assert first[:, 0].max() == 1.0 and np.all(np.abs(first) <= 1.0)
    np.testing.assert_array_equal(first[:, 2], action[2])


def test_recorded_dataset_holds_the_corrections(tmp_path):
    """Through `lerobot-latent-record`: Reach's demonstrator is a function of the state and the goal, so
    each recorded action is its act() at the recorded state, while the states moved by other actions."""
    env_cfg = PlanarReachEnvConfig(episode_length=30)
    cfg = RecordConfig(
        env=env_cfg,
        dataset=DatasetRecordConfig(repo_id="local/reach_dart", root=str(tmp_path / "d"), num_episodes=2),
        seed=0,
    )
    cfg.dataset.dart_noise = 0.05
    record_dataset(cfg)
    frames = LeRobotDataset("local/reach_dart", root=tmp_path / "d").hf_dataset.with_format("numpy")[:]
    states, actions, goals = frames[OBS_STATE], frames[ACTION], frames["goal"]
    demonstrator = ReachDemonstrator(speed=env_cfg.speed)
    demonstrator.env = env_cfg.make_env().unwrapped
    for state, action, goal in zip(states, actions, goals, strict=True):
        demonstrator.goal = goal.astype(np.float64)
        np.testing.assert_allclose(action, demonstrator.act({"agent_pos": state}), atol=1e-5)
    episode = frames["episode_index"] == 0
    moved = (states[episode][1:] - states[episode][:-1]) * env_cfg.fps
    assert np.abs(moved - actions[episode][:-1]).max() > 0.02


@pytest.mark.parametrize("sigma", [-0.1, float("nan")])
def test_bad_dart_noise_is_refused(tmp_path, sigma):
    cfg = RecordConfig(env=PlanarReachEnvConfig(), dataset=DatasetRecordConfig(root=str(tmp_path / "d")))
    cfg.dataset.dart_noise = sigma
    with pytest.raises(ValueError, match="--dataset.dart_noise must be"):
        record_dataset(cfg)
    assert not (tmp_path / "d").exists()
    with pytest.raises(ValueError, match="--dataset.dart_noise must be"):  # at parse time, for the CLI
        DatasetRecordConfig(dart_noise=sigma)


@EnvConfig.register_subclass("test_reach_without_velocities")
@dataclass
class ReachWithoutVelocities(PlanarReachEnvConfig):
    def action_velocity_of(self):
        return None


def test_task_without_velocities_is_refused(tmp_path):
    cfg = RecordConfig(env=ReachWithoutVelocities(), dataset=DatasetRecordConfig(root=str(tmp_path / "d")))
    cfg.dataset.dart_noise = 0.1
    with pytest.raises(ValueError, match="declares none"):
        record_dataset(cfg)
    cfg.dataset.dart_noise = 0.0
    assert DartNoise.of(cfg.env, 0.0) is None
