"""The baseline interfaces `end_effector` and `shared_autonomy`: mode mapping on the real envs, dwell, belief,
blending levels, safety, checkpoints, and a rollout through LeRobot's own `rollout`."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.foundations.operator_input import OperatorInputStep
from lerobot_latent.policies.end_effector import EndEffectorConfig, EndEffectorPolicy
from lerobot_latent.policies.end_effector.processor_end_effector import PROCESSOR_STEP_NAMES
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig, SharedAutonomyPolicy
from lerobot_latent.policies.shared_autonomy.belief import assistive_velocity, update_belief

STATE, ENV_STATE, LATENT, BUTTONS, ACTION = (
    "observation.state",
    "observation.environment_state",
    "observation.latent",
    "observation.buttons",
    "action",
)
#: Feed's home pose (`robosuite_tasks.feed.Feed.home_qpos`) and its gripper opening.
HOME = np.array([0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4, 0.01])
#: Feed's environment_state: the fork tip, then three morsel centres.
FEED_ENV_STATE = np.r_[np.zeros(3), [0.0, -0.08, 0.82], [0.09, 0.0, 0.82], [0.02, 0.05, 0.82]]
PROCESSOR_FILES = ("policy_preprocessor.json", "policy_postprocessor.json")
FEED_FEATURES = {
    "in": {
        STATE: PolicyFeature(type=FeatureType.STATE, shape=(8,)),
        ENV_STATE: PolicyFeature(type=FeatureType.ENV, shape=(12,)),
    },
    "out": {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(8,))},
}


def feed_policy(cls=EndEffectorPolicy, config_cls=EndEffectorConfig, **kwargs):
    config = config_cls(
        input_features=dict(FEED_FEATURES["in"]), output_features=dict(FEED_FEATURES["out"]), **kwargs
    )
    return cls(config)


def press(stick, mode=0.0, gripper=0.0, rows=1):
    """A batch of `rows` identical inputs."""
    return (
        np.tile(np.asarray(stick, dtype=np.float64), (rows, 1)),
        np.tile(np.array([gripper, mode, 0.0]), (rows, 1)),
    )


@pytest.fixture(scope="module")
def feed_env():
    import robosuite_tasks  # noqa: F401

    env = gym.make("robosuite_tasks/Feed-v0", episode_length=20)
    yield env
    env.close()


def test_plugin_registers_both_interfaces_with_lerobot():
    assert PreTrainedConfig.get_choice_class("end_effector") is EndEffectorConfig
    assert PreTrainedConfig.get_choice_class("shared_autonomy") is SharedAutonomyConfig
    assert get_policy_class("end_effector") is EndEffectorPolicy
    assert get_policy_class("shared_autonomy") is SharedAutonomyPolicy
    pre, _ = make_pre_post_processors(feed_policy().config)
    assert isinstance(pre.steps[0], OperatorInputStep)


def test_policy_point_is_the_env_fork_tip(feed_env):
    observation, _ = feed_env.reset(seed=0)
    policy = feed_policy()
    tip = policy.arm.point(observation["agent_pos"][:7].astype(np.float64))
    assert np.allclose(tip, observation["environment_state"][:3], atol=1e-4)


@pytest.mark.parametrize(
    "mode,stick,axis",
    [(0, [1.0, 0.0], 0), (0, [0.0, -1.0], 1), (1, [1.0, 0.0], 2)],
    ids=["mode0-x", "mode0-minus-y", "mode1-z"],
)
def test_each_mode_moves_the_feed_fork_tip_as_commanded(feed_env, mode, stick, axis):
    policy = feed_policy(switch_dwell_s=0.0)
    observation, _ = feed_env.reset(seed=1)
    start = observation["environment_state"][:3].copy()
    steps = 6
    for step in range(steps + mode):
        switching = step < mode
        latent, buttons = press([0.0, 0.0] if switching else stick, mode=1.0 if switching else 0.0)
        batch = {STATE: observation["agent_pos"], LATENT: latent, BUTTONS: buttons}
        action = policy.select_action(batch)[0].numpy()
        observation, *_ = feed_env.step(action)
        if switching:  # release the mode button
            policy.select_action({**batch, BUTTONS: press([0.0, 0.0])[1]})
    moved = observation["environment_state"][:3] - start
    intended = np.zeros(3)
    intended[axis] = np.sign(sum(stick))
    assert moved @ intended / np.linalg.norm(moved) > 0.95
    expected = policy.config.linear_speed * steps / policy.config.fps
    assert 0.5 * expected < np.linalg.norm(moved) < 1.2 * expected


def test_yaw_mode_turns_the_hand_about_the_vertical_and_keeps_the_fork_tip(feed_env):
    policy = feed_policy(switch_dwell_s=0.0)
    observation, _ = feed_env.reset(seed=2)
    task_env = feed_env.unwrapped.task_env
    start_tip = observation["environment_state"][:3].copy()
    start_rotation = task_env.site_pose(task_env.grip_site)[1]
    policy.select_action(
        {STATE: observation["agent_pos"], **dict(zip((LATENT, BUTTONS), press([0, 0], 1.0), strict=True))}
    )
    for _ in range(6):
        latent, buttons = press([0.0, 1.0])
        action = policy.select_action({STATE: observation["agent_pos"], LATENT: latent, BUTTONS: buttons})
        observation, *_ = feed_env.step(action[0].numpy())
    rotation = task_env.site_pose(task_env.grip_site)[1] @ start_rotation.T
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    assert yaw > 0.5 * policy.config.angular_speed * 6 / policy.config.fps
    assert np.linalg.norm(observation["environment_state"][:3] - start_tip) < 0.01


def test_planar_modes_move_the_end_effector_as_commanded():
    import lerobot_latent.tasks  # noqa: F401

    env = gym.make("lerobot_latent/PlanarCircle-v0", max_episode_steps=20)
    features = {STATE: PolicyFeature(type=FeatureType.STATE, shape=(5,))}
    config = EndEffectorConfig(
        robot="planar",
        linear_speed=0.3,
        fps=10,
        input_features=features,
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
    )
    policy = EndEffectorPolicy(config)
    for stick, direction in (([1.0, 0.0], [1.0, 0.0]), ([0.0, 1.0], [0.0, 1.0])):
        observation, _ = env.reset(seed=0)
        start = env.unwrapped.end_effectors()[0].copy()
        for _ in range(5):
            latent, buttons = press(stick)
            action = policy.select_action({STATE: observation["agent_pos"], LATENT: latent, BUTTONS: buttons})
            observation, *_ = env.step(action[0].numpy())
        moved = env.unwrapped.end_effectors()[0] - start
        assert moved @ np.array(direction) / np.linalg.norm(moved) > 0.99
        assert np.linalg.norm(moved) == pytest.approx(0.3 * 5 / 10, rel=0.1)
    # mode 1 (after the switch's dwell): the stick turns the last link about the end effector
    observation, _ = env.reset(seed=0)
    start, start_angle = env.unwrapped.end_effectors()[0].copy(), observation["agent_pos"].sum()
    for step in range(policy.config.dwell_steps + 5):
        latent, buttons = press([1.0, 0.0], mode=1.0 if step == 0 else 0.0)
        action = policy.select_action({STATE: observation["agent_pos"], LATENT: latent, BUTTONS: buttons})
        observation, *_ = env.step(action[0].numpy())
    assert observation["agent_pos"].sum() - start_angle == pytest.approx(0.5 * 5 / 10, rel=0.1)
    assert np.linalg.norm(env.unwrapped.end_effectors()[0] - start) < 0.02


def test_mode_switch_holds_the_arm_for_the_dwell_and_cycles_the_modes():
    policy = feed_policy(switch_dwell_s=0.25, fps=20)  # 5 steps
    state = HOME.copy()

    def act(stick, mode):
        latent, buttons = press(stick, mode)
        return policy.select_action({STATE: state, LATENT: latent, BUTTONS: buttons})[0, :7].numpy()

    moving = act([1.0, 0.0], 0.0)
    assert np.abs(moving).max() > 0
    held = [act([1.0, 0.0], 1.0)] + [act([1.0, 0.0], 0.0) for _ in range(4)]
    assert all(np.abs(h).max() == 0 for h in held)
    assert policy.switcher.mode[0] == 1
    after = act([1.0, 0.0], 0.0)  # mode 1: axis 0 drives z, not x
    assert np.abs(after).max() > 0 and not np.allclose(after, moving)
    for _ in range(2):  # holding the button is one switch; two more presses wrap around to mode 0
        act([0.0, 0.0], 1.0)
        act([0.0, 0.0], 1.0)
        act([0.0, 0.0], 0.0)
    assert policy.switcher.mode[0] == 0
    act([0.0, 0.0], 1.0)
    policy.reset()
    assert np.allclose(act([1.0, 0.0], 0.0), moving)


def test_gripper_entry_holds_the_last_press_until_reset():
    policy = feed_policy()

    def gripper(button):
        latent, buttons = press([0.0, 0.0], gripper=button)
        return float(policy.select_action({STATE: HOME, LATENT: latent, BUTTONS: buttons})[0, 7])

    assert [gripper(b) for b in (0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 1.0)] == [0, 1, 1, 1, -1, -1, 1]
    policy.reset()
    assert gripper(0.0) == 0.0


def test_non_finite_input_gives_zero_and_commands_stay_within_limits():
    policy = feed_policy(linear_speed=5.0, max_joint_velocity=0.3)
    state = np.zeros((3, 8))
    state[:, 3], state[:, 5] = -2.0, 1.5
    latent = np.array([[1.0, 1.0], [np.nan, 0.0], [0.5, -0.5]])  # numpy float64, as a person's code may send
    buttons = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    state[2, 0] = np.inf
    action = policy.select_action({STATE: state, LATENT: latent, BUTTONS: buttons})
    assert torch.isfinite(action).all()
    assert action[0, :7].abs().max() == pytest.approx(0.3, rel=1e-5)
    assert action[0, 7] == 1.0
    assert (action[1:] == 0).all()
    _, post = make_pre_post_processors(policy.config)
    assert (post(torch.full((1, 8), float("nan"))) == 0).all()
    assert post(torch.full((1, 8), 9.0)).max() <= 1.0


def test_evidence_towards_a_goal_raises_its_belief():
    goals = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]])
    belief = np.full((1, 3), 1 / 3)
    point, driven = np.zeros((1, 3)), np.ones((1, 3), dtype=bool)
    for _ in range(10):
        belief = update_belief(
            belief, np.array([[0.1, 0.0, 0.0]]), point, goals, driven, 10.0, 0.05, 0.1, 1e-3
        )
    assert belief[0, 0] > 0.6 and belief[0, 0] > belief[0, 1] > belief[0, 2]
    unchanged = update_belief(belief, np.zeros((1, 3)), point, goals, driven, 10.0, 0.05, 0.1, 0.0)
    assert np.allclose(unchanged, belief)
    # an input in components the mode does not drive is no evidence about them
    xy_only = np.array([[True, True, False]])
    up = update_belief(
        np.full((1, 3), 1 / 3), np.array([[0.0, 0.0, 0.1]]), point, goals, xy_only, 10, 0.05, 0.1, 0
    )
    assert np.allclose(up, 1 / 3)


@pytest.mark.parametrize(
    "level,alpha", [("no_assist", 0.0), ("low_assist", 1 / 3), ("high_assist", 2 / 3), ("full_assist", 1.0)]
)
def test_blending_levels_weight_the_assistive_twist(level, alpha):
    policy = feed_policy(SharedAutonomyPolicy, SharedAutonomyConfig, assistance=level, switch_dwell_s=0.0)
    human = feed_policy(switch_dwell_s=0.0)
    state, env_state = HOME[None], FEED_ENV_STATE[None]
    latent, buttons = press([0.6, -0.3])
    inputs = {"stick": latent, "buttons": buttons, "state": state}
    valid = np.ones(1, dtype=bool)
    human_twist = human.command_twist(inputs, valid)
    goals = env_state[:, 3:].reshape(1, 3, 3) + policy.config.hover
    blended = policy.command_twist({**inputs, "goals": goals}, valid)
    point = policy.arm.point(state[0, :7])[None]
    assist = np.zeros(6)
    assist[:3] = assistive_velocity(policy.belief, point, goals, 2.0, 0.1, "expected")[0]
    assert np.allclose(blended[0], (1 - alpha) * human_twist[0] + alpha * assist)
    assert np.linalg.norm(assist) > 0.01 and not np.allclose(human_twist[0], assist)
    if level == "high_assist":  # the paper: the assistive action has twice the human's weight
        assert np.allclose(blended[0], (human_twist[0] + 2 * assist) / 3)


def test_belief_restarts_every_episode():
    policy = feed_policy(SharedAutonomyPolicy, SharedAutonomyConfig)
    state, env_state = HOME, FEED_ENV_STATE
    for _ in range(5):
        policy.select_action(
            {STATE: state, ENV_STATE: env_state, LATENT: [1.0, 0.0], BUTTONS: [0.0, 0.0, 0.0]}
        )
    assert not np.allclose(policy.belief, 1 / 3)
    policy.reset()
    policy.select_action({STATE: state, ENV_STATE: env_state, LATENT: [0.0, 0.0], BUTTONS: [0.0, 0.0, 0.0]})
    assert np.allclose(policy.belief, 1 / 3)


def test_bad_settings_and_missing_inputs_give_clear_errors():
    with pytest.raises(ValueError, match="unknown twist component 'w'"):
        feed_policy(modes=[["x", "w"]])
    with pytest.raises(ValueError, match="--policy.assistance"):
        SharedAutonomyConfig(assistance="medium")
    with pytest.raises(KeyError, match="observation.latent"):
        feed_policy().select_action({STATE: torch.zeros(1, 8)})
    with pytest.raises(ValueError, match="--policy.robot=planar"):
        make_interface(EndEffectorConfig(), EnvConfig.get_choice_class("planar_sine")(), "/tmp/never")


def test_checkpoint_round_trip_through_lerobot_factories(tmp_path):
    env_cfg = EnvConfig.get_choice_class("robosuite_feed")()
    config = SharedAutonomyConfig(assistance="low_assist", switch_dwell_s=0.3)
    path = make_interface(config, env_cfg, tmp_path / "low_assist")
    assert (path / "README.md").read_text().count("shared_autonomy") > 0
    loaded = get_policy_class("shared_autonomy").from_pretrained(path)
    assert loaded.config.assistance == "low_assist" and loaded.config.switch_dwell_s == 0.3
    pre, post = make_pre_post_processors(loaded.config, pretrained_path=str(path))
    assert isinstance(pre.steps[0], OperatorInputStep)
    saved = [json.loads((path / name).read_text())["steps"] for name in PROCESSOR_FILES]
    assert {step["registry_name"] for steps in saved for step in steps} == set(PROCESSOR_STEP_NAMES)
    original = get_policy_class("shared_autonomy")(config)
    original_pre, original_post = make_pre_post_processors(config)
    observation = {
        STATE: torch.tensor(np.tile(HOME, (2, 1)), dtype=torch.float32),
        ENV_STATE: torch.tensor(np.tile(FEED_ENV_STATE, (2, 1)), dtype=torch.float32),
        "observation.robot_state": {
            "latent": torch.tensor([[1.0, 0.0], [0.0, 1.0]]),
            "buttons": torch.zeros(2, 3),
        },
    }
    for _ in range(3):
        ours = post(loaded.select_action(pre(dict(observation))))
        reference = original_post(original.select_action(original_pre(dict(observation))))
        assert torch.allclose(ours, reference) and ours.abs().max() > 0


class ConstantStick(gym.Wrapper):
    """Adds the operator input of a stick held at `stick` (a stand-in for the operator env wrapper)."""

    def __init__(self, env, stick):
        super().__init__(env)
        self.stick = np.asarray(stick, dtype=np.float32)
        self.tips = []
        operator = {
            "latent": gym.spaces.Box(-1.0, 1.0, shape=self.stick.shape, dtype=np.float32),
            "buttons": gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32),
        }
        # Vector envs batch only the keys of the observation space.
        self.observation_space = gym.spaces.Dict(
            {**env.observation_space.spaces, "robot_state": gym.spaces.Dict(operator), **operator}
        )

    def _with_input(self, observation):
        from lerobot_latent.foundations.operator_input import operator_observation

        self.tips.append(observation["environment_state"][:3].copy())
        return {**observation, **operator_observation(self.stick, np.zeros(3, dtype=np.float32))}

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return self._with_input(observation), info

    def step(self, action):
        observation, *rest = self.env.step(action)
        return (self._with_input(observation), *rest)


def test_lerobot_rollout_drives_feed_through_the_saved_checkpoint(tmp_path):
    """The path of `lerobot-eval`: LeRobot's `rollout` with the checkpoint's own processors."""
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    import robosuite_tasks  # noqa: F401

    env_cfg = EnvConfig.get_choice_class("robosuite_feed")()
    path = make_interface(EndEffectorConfig(), env_cfg, tmp_path / "end_effector")
    policy = get_policy_class("end_effector").from_pretrained(path)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(path))
    env_pre, env_post = make_env_pre_post_processors(env_cfg, policy.config)
    env = gym.vector.SyncVectorEnv(
        [lambda: ConstantStick(gym.make("robosuite_tasks/Feed-v0", episode_length=8), [0.0, 1.0])]
    )
    try:
        data = rollout(env, policy, env_pre, env_post, pre, post, seeds=[0])
        tips = env.envs[0].tips
    finally:
        env.close()
    assert data["action"].shape == (1, 8, 8)
    moved = tips[-1] - tips[0]
    assert moved[1] / np.linalg.norm(moved) > 0.95  # stick axis 1 drives +y in mode 0


def test_an_interface_checkpoint_naming_code_is_refused_before_loading(tmp_path):
    from lerobot_latent.checkpoints import CheckpointError

    path = make_interface(
        EndEffectorConfig(), EnvConfig.get_choice_class("robosuite_feed")(), tmp_path / "ee"
    )
    marker = tmp_path / "ran"
    pre = json.loads((path / PROCESSOR_FILES[0]).read_text())
    pre["steps"].insert(0, {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}})
    (path / PROCESSOR_FILES[0]).write_text(json.dumps(pre))
    with pytest.raises(CheckpointError, match="subprocess.Popen|class"):
        get_policy_class("end_effector").from_pretrained(path)
    assert not marker.exists()
