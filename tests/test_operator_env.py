"""The operator inside the environment, through LeRobot 0.4.4's own rollout (`lerobot-eval`'s path)."""

import numpy as np
import pytest
import torch
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy_all, rollout
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent.foundations.operator_input import DONE, OBS_LATENT
from lerobot_latent.operators.env import OperatorEnv
from lerobot_latent.tasks.planar.configs import (
    PlanarCircleEnvConfig,
    PlanarReachEnvConfig,
    PlanarRotateEnvConfig,
    PlanarSineEnvConfig,
)
from lerobot_latent.tasks.planar.kinematics import damped_least_squares
from tests.scripted_operators import ScriptedOperatorConfig


def load(checkpoint):
    policy = get_policy_class("latent_action").from_pretrained(checkpoint)
    pre, post = make_pre_post_processors(
        policy.config,
        pretrained_path=str(checkpoint),
        preprocessor_overrides={"device_processor": {"device": "cpu"}},
    )
    return policy, pre, post


def lerobot_rollout(cfg, policy, pre, post, seeds):
    vec = make_env(cfg, n_envs=len(seeds))[cfg.type][0]
    env_pre, env_post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=policy.config)
    data = rollout(vec, policy, env_pre, env_post, pre, post, seeds=seeds)
    return vec, data


def test_saved_preprocessor_starts_with_operator_input(cae_checkpoint):
    _, pre, _ = load(cae_checkpoint)
    assert type(pre.steps[0]).__name__ == "OperatorInputStep"


def test_operator_input_reaches_the_policy_unchanged_through_lerobot_rollout(cae_checkpoint):
    policy, pre, post = load(cae_checkpoint)
    cfg = PlanarSineEnvConfig(episode_length=15, operator=ScriptedOperatorConfig(done_when_reached=False))
    seeds = [3, 4]
    vec, data = lerobot_rollout(cfg, policy, pre, post, seeds)
    executed = data[ACTION].numpy()
    assert executed.shape == (2, 15, 5)
    for i, seed in enumerate(seeds):
        record = vec.envs[i].get_wrapper_attr("episodes")[0]
        assert record.seed == seed and record.participant == seed and record.steps == 15
        latents = np.stack(record.latent)
        assert np.ptp(latents) > 0.5  # the input varies, so a routing error would show
        raw = cfg.make_env()
        observation, _ = raw.reset(seed=seed)
        for t in range(15):
            batch = {
                OBS_STATE: torch.as_tensor(observation["agent_pos"])[None],
                OBS_LATENT: torch.as_tensor(latents[t])[None],
            }
            expected = post(policy.select_action(pre(batch))).numpy()[0]
            np.testing.assert_allclose(executed[i, t], expected, atol=1e-5)
            np.testing.assert_allclose(record.robot_state[t], observation["agent_pos"], atol=1e-6)
            observation, *_ = raw.step(executed[i, t])
        assert len(record.robot_state) == 16


def test_policy_latent_dim_unlike_operator_axes_is_a_clear_error(cae_checkpoint):
    policy, pre, post = load(cae_checkpoint)
    cfg = PlanarSineEnvConfig(episode_length=5, operator_axes=2, operator=ScriptedOperatorConfig())
    with pytest.raises(ValueError, match="--env.operator_axes=1"):
        lerobot_rollout(cfg, policy, pre, post, seeds=[0])


def test_no_operator_gives_a_clear_error_for_a_latent_policy(cae_checkpoint):
    policy, pre, post = load(cae_checkpoint)
    from lerobot_latent.foundations.operator_contract import NoOperatorConfig

    cfg = PlanarSineEnvConfig(episode_length=5, operator=NoOperatorConfig())
    with pytest.raises(KeyError, match="observation.latent"):
        lerobot_rollout(cfg, policy, pre, post, seeds=[0])


@pytest.mark.parametrize(
    "config_class", [PlanarSineEnvConfig, PlanarRotateEnvConfig, PlanarCircleEnvConfig, PlanarReachEnvConfig]
)
def test_done_press_ends_the_episode_and_success_is_the_goal_within_tolerance(config_class):
    """A scripted arm controller drives the view's position to the target; the operator presses done there."""
    cfg = config_class(operator=ScriptedOperatorConfig(), episode_length=200)
    env = cfg.make_env(render_mode=None, with_operator=True)
    wrapper = env.get_wrapper_attr("view")
    observation, info = env.reset(seed=7)
    assert not info["is_success"] and np.asarray(observation["latent"]).shape == (cfg.operator_axes,)
    unwrapped = env.unwrapped
    terminated = truncated = False
    while not (terminated or truncated):
        action = controller_towards_target(unwrapped, wrapper, info["operator_target"])
        observation, _, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    assert observation["buttons"][DONE] == 1.0 and info["is_success"]
    record = env.get_wrapper_attr("episodes")[-1]
    assert record.done_pressed and record.success[-1] and not any(record.success[:-1])
    assert record.trajectory_length() > 0 and record.joystick_input(cfg.fps**-1) > 0


def controller_towards_target(env, view, target):
    """Joint velocities that move the view's position toward `target` (damped least squares)."""
    q = env.q
    eps = 1e-5
    position = view.position(env)
    columns = []
    for j in range(len(q)):
        env.q = q.copy()
        env.q[j] += eps
        columns.append((view.position(env) - position) / eps)
    env.q = q
    error = np.clip(np.asarray(target) - position, -0.05, 0.05) / env.dt
    velocity = damped_least_squares(np.stack(columns, axis=1), error, 0.05)
    if env.n_arms == 2:  # Rotate: also keep the grip closed (its demonstrator's correction)
        from lerobot_latent.tasks.planar.rotate import rotate_action

        velocity = rotate_action(env, q, float(error[0]))
    return np.clip(velocity, -env.max_joint_velocity, env.max_joint_velocity).astype(np.float32)


def test_early_done_is_a_failure_judged_at_that_moment():
    cfg = PlanarSineEnvConfig(operator=ScriptedOperatorConfig(done_after=3))
    env = cfg.make_env(with_operator=True)
    env.reset(seed=0)
    results = [env.step(np.zeros(5, dtype=np.float32)) for _ in range(3)]
    assert [r[2] for r in results] == [False, False, True]
    assert not results[-1][4]["is_success"]


def test_participant_is_deterministic_and_persists_across_resets():
    cfg = PlanarReachEnvConfig(operator=ScriptedOperatorConfig())
    runs = []
    for _ in range(2):
        env = cfg.make_env(with_operator=True)
        _, first = env.reset(seed=11)
        operator = env.get_wrapper_attr("operator")
        _, second = env.reset(seed=12)
        assert env.get_wrapper_attr("operator") is operator and operator.episodes == 2
        assert first["participant"] == second["participant"] == 11
        runs.append((first["goal"], second["goal"], first["operator_latent"], second["operator_latent"]))
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(runs[0][0], runs[0][1])
    explicit = PlanarReachEnvConfig(operator=ScriptedOperatorConfig(), participant=5).make_env(
        with_operator=True
    )
    assert explicit.reset(seed=11)[1]["participant"] == 5


def test_eval_policy_all_counts_done_presses_and_reports_success(cae_checkpoint):
    policy, pre, post = load(cae_checkpoint)
    cfg = PlanarSineEnvConfig(episode_length=30, operator=ScriptedOperatorConfig(done_after=4))
    envs = make_env(cfg, n_envs=2)
    env_pre, env_post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=policy.config)
    info = eval_policy_all(envs, policy, env_pre, env_post, pre, post, n_episodes=4, start_seed=0)
    assert info["overall"]["n_episodes"] == 4
    vec = envs[cfg.type][0]
    counted = [r for i in range(2) for r in vec.envs[i].get_wrapper_attr("episodes") if r.seed is not None]
    assert sorted(r.seed for r in counted) == [0, 1, 2, 3]
    assert all(r.steps == 4 and r.done_pressed for r in counted)
    per_episode = info["per_task"][0]["metrics"]["successes"]
    assert per_episode == [r.success[-1] for r in sorted(counted, key=lambda r: r.seed)]


def test_a_task_without_a_view_names_the_fix():
    import gymnasium as gym

    with pytest.raises(ValueError, match="--env.operator.type=none"):
        OperatorEnv(gym.make("CartPole-v1"), ScriptedOperatorConfig(), view=None)


def test_operator_env_declares_its_observation_keys():
    env = PlanarCircleEnvConfig(operator=ScriptedOperatorConfig()).make_env(with_operator=True)
    assert isinstance(env.get_wrapper_attr("operator_config"), ScriptedOperatorConfig)
    assert isinstance(env.env.env, OperatorEnv)  # TimeLimit(OrderEnforcing(OperatorEnv(task)))
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert set(env.observation_space.spaces) == {"agent_pos", "robot_state", "latent", "buttons"}


@pytest.mark.parametrize(
    "config_class", [PlanarSineEnvConfig, PlanarRotateEnvConfig, PlanarCircleEnvConfig, PlanarReachEnvConfig]
)
def test_lerobot_make_env_has_the_time_limit_and_renders_frames(config_class):
    cfg = config_class(operator=ScriptedOperatorConfig(), episode_length=7)
    vec = make_env(cfg, n_envs=2)[cfg.type][0]
    vec.reset(seed=[0, 1])
    assert vec.call("_max_episode_steps") == (7, 7)
    frame = vec.envs[0].render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    vec.close()


def test_a_trial_seed_gives_every_participant_the_same_goal_but_their_own_noise():
    infos = []
    for participant in (1, 2):
        cfg = PlanarSineEnvConfig(operator=ScriptedOperatorConfig(), participant=participant)
        infos.append(cfg.make_env(with_operator=True).reset(seed=30)[1])
    np.testing.assert_array_equal(infos[0]["goal"], infos[1]["goal"])
    assert not np.array_equal(infos[0]["operator_latent"], infos[1]["operator_latent"])
