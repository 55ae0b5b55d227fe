"""The Rotate, Circle and Reach tasks: kinematics, the closed-chain grip, and their demonstrators."""

import gymnasium as gym
import numpy as np
import pytest

import lerobot_latent.tasks  # noqa: F401  (registers the envs)
from lerobot_latent.tasks.planar import kinematics
from lerobot_latent.tasks.planar.configs import (
    PlanarCircleEnvConfig,
    PlanarReachEnvConfig,
    PlanarRotateEnvConfig,
)
from lerobot_latent.tasks.planar.rotate import (
    BoxGrip,
    PlanarRotateEnv,
    end_effector_pose,
    pose_inverse_kinematics,
    pose_jacobian,
    rotate_action,
    wrap_angle,
)


def test_pose_jacobian_matches_finite_differences():
    q = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    jac = pose_jacobian(q, 1.0)
    eps = 1e-6
    numeric = np.stack(
        [
            (end_effector_pose(q + eps * e, 1.0, np.zeros(2)) - end_effector_pose(q, 1.0, np.zeros(2))) / eps
            for e in np.eye(5)
        ],
        axis=1,
    )
    np.testing.assert_allclose(jac, numeric, atol=1e-5)


def test_pose_inverse_kinematics_reaches_position_and_orientation():
    target = np.array([-0.5, 2.4, 0.2])
    base = np.array([-2.0, 0.0])
    q = pose_inverse_kinematics(target, np.array([1.3, 0.2, -0.4, -0.5, -0.6]), 1.0, base)
    pose = end_effector_pose(q, 1.0, base)
    np.testing.assert_allclose(pose[:2], target[:2], atol=1e-6)
    assert abs(wrap_angle(pose[2] - target[2])) < 1e-6


def test_box_pose_round_trips_through_the_grip():
    grip = BoxGrip()
    center, angle = np.array([0.3, 2.2]), 0.35
    recovered_center, recovered_angle = grip.box_pose(grip.gripper_poses(center, angle))
    np.testing.assert_allclose(recovered_center, center, atol=1e-12)
    assert recovered_angle == pytest.approx(angle)


def test_rotate_initial_states_close_the_chain_and_differ_per_episode():
    env = PlanarRotateEnv()
    first, _ = env.reset(seed=0)
    assert env.task_error(env.q) < 1e-6
    second, _ = env.reset(seed=1)
    assert not np.allclose(first["agent_pos"], second["agent_pos"])


def test_rotate_action_rotates_the_box_about_its_pivot_and_keeps_the_grip():
    env = PlanarRotateEnv()
    env.reset(seed=3)
    center, angle = env.box_pose()
    pivot = env.grip.pivot_point(center, angle)
    for _ in range(20):
        env.step(rotate_action(env, env.q, 0.2))
    new_center, new_angle = env.box_pose()
    # Damped least squares lags the commanded twist slightly; the grip correction keeps the chain closed.
    assert new_angle - angle == pytest.approx(0.4, abs=0.01)
    np.testing.assert_allclose(env.grip.pivot_point(new_center, new_angle), pivot, atol=0.01)
    assert env.task_error(env.q) < 5e-3


def test_breaking_the_grip_is_a_task_error():
    env = PlanarRotateEnv()
    env.reset(seed=0)
    q = env.q.copy()
    q[0] += 0.1  # move only the left arm's shoulder
    assert env.task_error(q) > 0.1


@pytest.mark.parametrize("config_class", [PlanarRotateEnvConfig, PlanarCircleEnvConfig, PlanarReachEnvConfig])
def test_demonstrations_succeed_within_velocity_limits(config_class):
    config = config_class()
    env = config.make_env()
    demonstrator = config.make_demonstrator()
    assert isinstance(env.unwrapped, gym.Env)
    for seed in range(3):
        observation, info = env.reset(seed=seed)
        demonstrator.reset(env, observation, info, np.random.default_rng(seed))
        done = False
        while not done:
            action = demonstrator.act(observation)
            assert np.all(np.abs(action) <= config.max_joint_velocity)
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert info["is_success"], f"{config.type} episode {seed}: task error {info['task_error']}"


def test_circle_demonstrator_follows_a_circle_when_the_radial_speed_is_zero():
    config = PlanarCircleEnvConfig()
    env = config.make_env()
    demonstrator = config.make_demonstrator()
    observation, info = env.reset(seed=0)
    demonstrator.reset(env, observation, info, np.random.default_rng(0))
    demonstrator.components = np.array([1.0, 0.0])
    annulus = env.unwrapped.annulus
    radius = annulus.polar(kinematics.end_effector(observation["agent_pos"], 1.0))[0]
    for _ in range(30):
        observation, *_ = env.step(demonstrator.act(observation))
    assert annulus.polar(kinematics.end_effector(observation["agent_pos"], 1.0))[0] == pytest.approx(
        radius, abs=0.01
    )


def test_reach_demonstrator_arrives_at_its_goal():
    config = PlanarReachEnvConfig()
    env = config.make_env()
    demonstrator = config.make_demonstrator()
    observation, info = env.reset(seed=0)
    spec = demonstrator.reset(env, observation, info, np.random.default_rng(0))
    for _ in range(config.episode_length):
        observation, *_ = env.step(demonstrator.act(observation))
    assert np.linalg.norm(kinematics.end_effector(observation["agent_pos"], 1.0) - spec.goal) < 0.02


def test_end_effectors_of_two_arms_batched_and_single():
    env = PlanarRotateEnv()
    q = np.random.default_rng(0).uniform(-1, 1, (4, env.n_arms * env.n_joints))
    tips = env.end_effectors(q)
    assert tips.shape == (4, 2, 2)
    for arm in range(2):
        joints = q[:, arm * env.n_joints : (arm + 1) * env.n_joints]
        np.testing.assert_allclose(
            tips[:, arm], kinematics.end_effector(joints, env.link_length, env.bases[arm])
        )
    np.testing.assert_allclose(env.end_effectors(q[0]), tips[0])


@pytest.mark.parametrize(
    ("action", "message"),
    [(0.5 + 1j, "complex128"), (None, "got None"), ("0.1", "<U3"), (True, "bool")],
)
def test_an_action_that_is_not_real_is_refused_saying_what_is_expected(action, message):
    env = gym.make("lerobot_latent/PlanarSine-v0").unwrapped
    env.reset(seed=0)
    before = env.q.copy()
    shape = env.action_space.shape
    bad = None if action is None else np.full(shape, action)
    with pytest.raises(TypeError, match=rf"action must be a real array of shape \({shape[0]},\).*{message}"):
        env.step(bad)
    np.testing.assert_array_equal(env.q, before)
