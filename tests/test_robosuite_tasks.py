"""The robosuite assistive tasks: registration, observations, determinism, bad input, demonstrators."""

import os

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import robosuite  # noqa: E402

import robosuite_tasks  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig, RobosuiteGraspConfig, RobosuitePourConfig  # noqa: E402
from robosuite_tasks import GYM_IDS  # noqa: E402

CONFIGS = {"Feed": RobosuiteFeedConfig, "Pour": RobosuitePourConfig, "Grasp": RobosuiteGraspConfig}


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def task(request):
    """(task name, config, env) per task; the env is shared by the tests of the module."""
    cfg = CONFIGS[request.param](episode_length=30)
    env = cfg.make_env()
    yield request.param, cfg, env
    env.close()


def test_every_task_is_registered_with_robosuite_and_gymnasium():
    assert robosuite_tasks.available_tasks() == sorted(GYM_IDS)
    for name, gym_id in GYM_IDS.items():
        assert name in robosuite.ALL_ENVIRONMENTS
        assert gym_id in gym.registry
    assert "AssistiveEnv" not in robosuite.ALL_ENVIRONMENTS


def test_unknown_task_lists_the_available_ones():
    with pytest.raises(ValueError, match="Unknown assistive task 'Stir'") as error:
        robosuite_tasks.AssistiveTaskEnv(task="Stir")
    assert str(sorted(GYM_IDS)) in str(error.value)


def test_env_resets_and_steps_headless_with_lerobot_keys(task):
    name, cfg, env = task
    observation, info = env.reset(seed=3)
    assert set(observation) == {"agent_pos", "environment_state"}
    assert observation["agent_pos"].shape == (8,) and observation["agent_pos"].dtype == np.float32
    assert observation["environment_state"].shape == (cfg.environment_state_dim,)
    assert env.observation_space.contains(observation)
    assert info["goal"].shape == (len(env.unwrapped.goal_names),) and info["task"]
    assert env.unwrapped._max_episode_steps == 30
    for step in range(30):
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.1)
        assert isinstance(info["is_success"], bool)
        assert truncated == (step == 29) and not terminated
    # The hidden goal is exposed in info only, never in the observation.
    goal = info["goal"]
    assert not any(np.allclose(value[: goal.size], goal) for value in observation.values())


def test_reset_is_deterministic_for_a_seed(task):
    _, _, env = task
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, size=(5, 8))

    def rollout(seed):
        observation, info = env.reset(seed=seed)
        for action in actions:
            observation, *_ = env.step(action)
        return np.concatenate([observation["agent_pos"], observation["environment_state"], info["goal"]])

    np.testing.assert_array_equal(rollout(11), rollout(11))
    assert not np.array_equal(rollout(11), rollout(12))


def test_the_lean_substeps_command_exactly_what_robosuites_control_does(task, monkeypatch):
    """`AssistiveEnv._pre_action` between policy steps: the same states, bit for bit, as robosuite's own
    control every substep (random arm velocities and gripper presses, so the gripper moves in Grasp)."""
    _, _, env = task
    task_env = env.unwrapped.task_env
    rng = np.random.default_rng(3)
    actions = np.c_[rng.uniform(-1, 1, size=(12, 7)), rng.choice([-1.0, 1.0], size=12)]

    def rollout():
        env.reset(seed=5)
        states = []
        for action in actions:
            observation, *_ = env.step(action)
            data = task_env.sim.data
            states.append(np.concatenate([data.qpos, data.qvel, data.ctrl, observation["environment_state"]]))
        return np.array(states)

    lean = rollout()
    assert task_env._substep_parts  # the lean path ran
    monkeypatch.setattr(task_env, "_lean_substep_parts", lambda: None)
    robosuites = rollout()
    assert task_env._substep_parts is None
    np.testing.assert_array_equal(lean, robosuites)
    assert np.abs(np.diff(lean[:, : len(task_env.arm_qpos_indexes)], axis=0)).max() > 1e-3  # it moved


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(7), r"shape \(8,\)"),
        (np.zeros((2, 8)), r"shape \(8,\)"),
        (np.r_[np.zeros(7), np.nan], "finite"),
    ],
)
def test_bad_action_is_refused_and_leaves_the_simulation_untouched(task, action, message):
    _, _, env = task
    env.reset(seed=0)
    before = env.unwrapped.task_env.sim.get_state().flatten().copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.task_env.sim.get_state().flatten(), before)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.full(8, 0.5 + 1j), "complex128"),
        (None, "got None"),
        (["0.1"] * 8, "<U3"),
        (np.ones(8, dtype=bool), "bool"),
    ],
)
def test_an_action_that_is_not_real_is_refused_saying_what_is_expected(task, action, message):
    _, _, env = task
    env.reset(seed=0)
    before = env.unwrapped.task_env.sim.get_state().flatten().copy()
    with pytest.raises(TypeError, match=rf"real array of shape \(8,\).*{message}"):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.task_env.sim.get_state().flatten(), before)


def test_camera_observation_is_uint8_hwc():
    env = RobosuiteFeedConfig(camera_name="agentview", image_size=64, episode_length=2).make_env()
    observation, _ = env.reset(seed=0)
    image = observation["pixels"]["agentview"]
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8 and image.std() > 0
    env.close()


def test_pour_refuses_too_few_balls():
    with pytest.raises(ValueError, match="at least 20"):
        robosuite.make("Pour", num_balls=10)


def test_pour_refuses_balls_that_do_not_fit_the_cup():
    with pytest.raises(ValueError, match="do not fit the cup"):
        robosuite.make("Pour", num_balls=60)


def test_pour_balls_have_varied_sizes_within_the_spread():
    env = robosuite.make("Pour", num_balls=24, ball_radius=0.006, ball_size_spread=0.1)
    radii = env.ball_radii
    assert len(np.unique(radii)) == 24 and radii.min() >= 0.0054 - 1e-9 and radii.max() <= 0.0066 + 1e-9
    env.close()


def test_pour_cup_frame_and_inside_cup_match_the_cup_geometry():
    from robosuite_tasks.pour import CUP_FLARE, CUP_HEIGHT, CUP_INNER_RADIUS, Pour

    env = robosuite.make("Pour", num_balls=24)
    env.reset()
    cup_position, cup_rotation = env.cup_pose()
    local = np.array([[0.0, 0.0, CUP_HEIGHT / 2], [0.0, 0.0, CUP_HEIGHT + 0.01], [0.0, 0.0, -0.01]])
    np.testing.assert_allclose(env.cup_frame(cup_position + local @ cup_rotation.T), local, atol=1e-9)
    assert Pour.inside_cup(local).tolist() == [True, False, False]
    # The wall leans out by the flare: just inside the rim's radius is in, just outside is out.
    rim = CUP_INNER_RADIUS + np.tan(CUP_FLARE) * (CUP_HEIGHT - 0.001)
    points = np.array([[rim - 0.001, 0.0, CUP_HEIGHT - 0.001], [rim + 0.001, 0.0, CUP_HEIGHT - 0.001]])
    assert Pour.inside_cup(points).tolist() == [True, False]
    # At reset every ball has settled inside the cup.
    assert env.ball_counts() == (24, 0)
    env.close()


def test_light_configs_module_does_not_import_robosuite():
    import subprocess
    import sys

    code = (
        "import sys, lerobot_policy_latent_action; print(any(m.startswith('robosuite') for m in sys.modules))"
    )
    assert (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"
    )


@pytest.mark.parametrize("config", [RobosuiteFeedConfig, RobosuitePourConfig])
def test_demonstrator_succeeds_on_fixed_seeds(config):
    cfg = config()
    env, demonstrator = cfg.make_env(), cfg.make_demonstrator()
    outcomes = []
    for seed in (100, 101):
        observation, info = env.reset(seed=seed)
        spec = demonstrator.reset(env, observation, info, np.random.default_rng(seed))
        assert spec.goal.shape == (len(demonstrator.goal_names),)
        done = False
        while not done:
            observation, _, terminated, truncated, info = env.step(demonstrator.act(observation))
            done = terminated or truncated
        outcomes.append(info["is_success"])
    env.close()
    assert all(outcomes), outcomes


def test_pour_demonstrator_tilts_within_its_limits_and_ends_upright():
    cfg = RobosuitePourConfig()
    env, demonstrator = cfg.make_env(), cfg.make_demonstrator()
    observation, info = env.reset(seed=7)
    demonstrator.reset(env, observation, info, np.random.default_rng(7))
    tilts, phases, done = [0.0], set(), False
    while not done:
        action = demonstrator.act(observation)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action[:7]) <= cfg.max_joint_velocity + 1e-6)
        tilts.append(demonstrator.tilt)
        phases.add(demonstrator.phase)
        observation, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env.close()
    rates = np.diff(tilts) / demonstrator.dt
    assert np.abs(np.diff(rates)).max() <= demonstrator.max_tilt_acceleration * demonstrator.dt + 1e-9
    assert min(tilts) >= -1e-6 and max(tilts) <= demonstrator.max_tilt + 1e-6
    assert phases >= {"pour", "pause", "straighten"} and abs(tilts[-1]) < 1e-3
    assert info["is_success"], info


def test_end_effectors_are_the_tool_tip_at_any_arm_state(task):
    """Forward kinematics of the hand and the tool tip (Feed: the fork's tines, Pour: the cup's lip) at a
    given state, leaving the simulation where it was."""
    name, _, env = task
    unwrapped = env.unwrapped
    first, _ = env.reset(seed=1)
    expected = {"Feed": "tip", "Pour": "lip", "Grasp": "grip_site"}[name]
    assert unwrapped.task_env.tool_tip_site.endswith(expected)
    tip = unwrapped.task_env.site_pose(unwrapped.task_env.tool_tip_site)[0]
    hand = unwrapped.task_env.site_pose(unwrapped.task_env.grip_site)[0]
    np.testing.assert_allclose(unwrapped.end_effectors(first["agent_pos"]), [hand, tip], atol=1e-5)
    if name == "Feed":
        np.testing.assert_allclose(tip, first["environment_state"][:3], atol=1e-5)
    for _ in range(5):
        moved, *_ = env.step(np.array([0.5, 0.5, 0, 0, 0, 0.5, 0, 1], dtype=np.float32))
    sim = unwrapped.task_env.sim
    qpos = np.array(sim.data.qpos)
    sim.forward()  # after a step, positions lag the joints by the last physics substep
    now = unwrapped.task_env.site_pose(unwrapped.task_env.tool_tip_site)[0]
    assert np.linalg.norm(now - tip) > 0.01
    both = unwrapped.end_effectors(np.stack([first["agent_pos"], moved["agent_pos"]]))
    assert both.shape == (2, 2, 3)
    np.testing.assert_allclose(both[:, 1], [tip, now], atol=1e-5)
    np.testing.assert_array_equal(sim.data.qpos, qpos)


def test_bent_reach_joins_its_ends_and_bends_within_its_limits():
    from robosuite_tasks.control import bent_reach

    start, end = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.4, 1.1])
    for seed in range(20):
        reach = bent_reach(start, end, np.random.default_rng(seed), (1.0, 2.0), 0.06, 0.02, 0.3)
        np.testing.assert_allclose(reach.position(0.0), start)
        np.testing.assert_allclose(reach.position(reach.duration + 1.0), end)
        bend = reach.via - (start + end) / 2
        assert 1.0 <= reach.duration <= 2.0 and abs(reach.warp) <= 0.3 and 0.0 <= bend[2] <= 0.06
        # The sideways bend is horizontal and across the line (x, y ⟂ (0.3, 0.4)).
        assert bend[:2] @ [0.3, 0.4] == pytest.approx(0.0, abs=1e-12)
