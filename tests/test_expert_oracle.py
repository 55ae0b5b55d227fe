"""The expert operator's oracle (`OperatorView.effect`, `lerobot_latent.operators.oracle`): its prediction
matches the motion LeRobot's rollout then produces, probing changes neither the env nor the policy, and a
missing or bad checkpoint path is refused naming the flag."""

import copy
import dataclasses

import numpy as np
import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.envs.utils import close_envs
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy_all

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.operators.configuration_rational import ExpertOperatorConfig
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig
from lerobot_latent.studies.eating import condition_operator, feed_env_config
from lerobot_latent.studies.rollouts import run_condition
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
from tests.probing_operators import ProbingOperatorConfig

torch.set_num_threads(1)


def operator_env(env):
    """The `OperatorEnv` inside gymnasium's wrappers."""
    while not hasattr(env, "oracle"):
        env = env.env
    return env


def rollout_with_probes(env_cfg, path, steps: int):
    """One episode of `steps` steps through LeRobot's `eval_policy_all`; the operator's log and record."""
    env_cfg.episode_length = steps
    policy_cfg = PreTrainedConfig.from_pretrained(path)
    policy_cfg.pretrained_path, policy_cfg.device = path, "cpu"
    envs = make_env(env_cfg, n_envs=1)
    try:
        policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg).eval()
        processors = (
            *make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg),
            *make_pre_post_processors(policy_cfg=policy_cfg, pretrained_path=path),
        )
        with torch.no_grad():
            eval_policy_all(envs, policy, *processors, n_episodes=1, start_seed=0)
        wrapper = operator_env(next(iter(next(iter(envs.values())).values())).envs[0])
        return wrapper.operator.log, wrapper.episodes[0]
    finally:
        close_envs(envs)


def prediction_errors(log, record, settle: int = 0) -> np.ndarray:
    """Relative error of each predicted one-step motion of a stick input (not a press, and `settle` steps
    clear of a press's dwell) against the motion that followed."""
    points = np.asarray(record.end_effector, dtype=np.float64)
    pressed = [entry["t"] for entry in log if entry["pressed"]]
    errors = []
    for entry in log[: record.steps]:
        t = entry["t"]
        if any(0 <= t - p <= 10 + settle for p in pressed) or not np.any(entry["latent"]):
            continue
        actual = points[t + 1] - points[t]
        errors.append(np.linalg.norm(entry["predicted"] - actual) / np.linalg.norm(actual))
    return np.asarray(errors)


def test_the_oracle_predicts_a_latent_policy_exactly_on_a_planar_task(cae_checkpoint):
    env_cfg = PlanarSineEnvConfig(
        operator=ProbingOperatorConfig(interface=str(cae_checkpoint)), operator_axes=1, render_mode=None
    )
    log, record = rollout_with_probes(env_cfg, cae_checkpoint, steps=30)
    errors = prediction_errors(log, record)
    assert len(errors) >= 25 and errors.max() < 1e-4
    moved = np.linalg.norm(np.diff(np.asarray(record.end_effector), axis=0), axis=1)
    assert moved.mean() > 1e-3  # the stick moved the arm, so the match is not 0 = 0


def test_the_oracle_predicts_shared_autonomy_through_its_modes_on_feed(tmp_path):
    policy = SharedAutonomyConfig(assistance="high_assist")
    env_cfg = RobosuiteFeedConfig(operator_axes=2, num_modes=len(policy.modes), render_mode=None)
    path = make_interface(policy, env_cfg, tmp_path / "high_assist")
    env_cfg.operator = ProbingOperatorConfig(interface=str(path), presses=(15,))
    log, record = rollout_with_probes(env_cfg, path, steps=40)
    assert {entry["mode"] for entry in log} == {0, 1}
    errors = prediction_errors(log, record, settle=1)
    # robosuite's joint-velocity controller tracks the command with the arm's dynamics: a few % lag.
    assert len(errors) >= 20 and np.median(errors) < 0.05 and errors.max() < 0.15


def mujoco_arrays(env) -> dict[str, np.ndarray]:
    """Every array of the env's MjData except `efc_AR_*`: scratch of the PGS/noslip solvers (unused by the
    default Newton solver) that shares memory with MuJoCo's stack, which `mj_kinematics` uses."""
    data = env.unwrapped.task_env.sim.data._data
    names = [name for name in dir(data) if not name.startswith(("_", "efc_AR"))]
    return {
        name: np.array(getattr(data, name)) for name in names if isinstance(getattr(data, name), np.ndarray)
    }


def test_probing_changes_neither_the_env_nor_the_shadow_policy(tmp_path):
    policy = SharedAutonomyConfig(assistance="low_assist")
    env_cfg = RobosuiteFeedConfig(operator_axes=2, num_modes=len(policy.modes), render_mode=None)
    path = make_interface(policy, env_cfg, tmp_path / "low_assist")
    env_cfg.operator = ProbingOperatorConfig(interface=str(path), presses=(3,))
    probed, twin = (operator_env(env_cfg.make_env(with_operator=True)) for _ in range(2))
    action = np.full(8, 0.1, dtype=np.float32)
    try:
        for env in (probed, twin):
            observation, _ = env.reset(seed=1)
            for _ in range(6):  # past a press: a mode, a dwell and a belief to keep
                observation, *_ = env.step(action)
        oracle, shadow = probed.oracle, probed.oracle.policy

        def episode_state():
            switcher = shadow.switcher
            return [
                copy.deepcopy(a) for a in (switcher.mode, switcher.dwell, switcher.was_pressed, shadow.belief)
            ]

        state = episode_state()
        assert state[0].tolist() == [1] and len(state[3]) == 1
        before = mujoco_arrays(probed)
        position = probed.view.position(probed.unwrapped)
        sticks = np.random.default_rng(0).uniform(-1, 1, (12, 2))
        first = oracle.effect(observation, sticks, 0)
        assert np.abs(first).max() > 1e-4
        assert np.array_equal(oracle.effect(observation, sticks, 1), np.zeros((12, 3)))  # the switch's dwell
        oracle.effect(observation, sticks, 2)
        after = mujoco_arrays(probed)
        assert [
            name for name in before if not np.array_equal(before[name], after[name], equal_nan=True)
        ] == []
        assert np.array_equal(probed.view.position(probed.unwrapped), position)
        np.testing.assert_equal(episode_state(), state)
        assert np.array_equal(oracle.effect(observation, sticks, 0), first)  # a probe is a pure function
        for env in (probed, twin):  # and the simulation goes on exactly as without the probes
            for _ in range(3):
                env.step(action)
        assert mujoco_arrays(probed)["qpos"].tolist() == mujoco_arrays(twin)["qpos"].tolist()
        np.testing.assert_equal(probed.episodes[-1].end_effector, twin.episodes[-1].end_effector)
    finally:
        probed.close()
        twin.close()


def test_a_missing_or_bad_interface_path_names_the_flag(tmp_path):
    for interface in (None, str(tmp_path / "nowhere")):
        env_cfg = RobosuiteFeedConfig(operator=ExpertOperatorConfig(interface=interface), render_mode=None)
        with pytest.raises((ValueError, FileNotFoundError), match="--env.operator.interface"):
            env_cfg.make_env(with_operator=True)


def test_the_study_gives_the_expert_each_condition_checkpoint(tmp_path):
    """`condition_operator` fills in the expert's checkpoint; the expert then runs a condition end to end."""
    from lerobot_latent.operators.configuration_rational import RationalOperatorConfig

    rational = RationalOperatorConfig()
    assert condition_operator(rational, tmp_path) is rational
    policy = SharedAutonomyConfig(assistance="full_assist")
    path = make_interface(policy, RobosuiteFeedConfig(), tmp_path / "full_assist")
    expert = condition_operator(ExpertOperatorConfig(), path)
    assert dataclasses.asdict(expert)["interface"] == str(path)
    trials = run_condition(feed_env_config(expert, len(policy.modes), 2, time_limit_s=4.0), path, 1, 0, 1)
    assert len(trials) == 1 and trials[0].completion_time_s > 0
