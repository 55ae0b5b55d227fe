"""Goal-ward authority on a planar task with a known answer: an end-effector stick moving (x, y)."""

import numpy as np
import pytest

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.evaluation.authority import band_edges, goal_ward_speed, measure_authority, stick_grid
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.training.data import episode_indices, load_columns

SPEED = 0.4  # the end-effector interface's speed per stick axis at full deflection (units/s)


def test_goal_ward_speed_is_the_best_input_toward_the_goal():
    grid = stick_grid(2, 3)
    assert grid.shape == (9, 2) and {tuple(row) for row in grid} >= {(-1, -1), (0, 0), (1, 1)}
    motion = grid * 0.1  # one step of 0.1 s moves the point by the stick times 1 unit/s
    assert goal_ward_speed(motion, np.zeros(2), np.array([0.0, 5.0]), 0.1) == pytest.approx(1.0)
    assert goal_ward_speed(motion, np.zeros(2), np.array([3.0, 3.0]), 0.1) == pytest.approx(np.sqrt(2))
    assert band_edges(2.4) == [0.0, 1.0, 2.0, 2.4, 3.5999999999999996, 4.8, float("inf")]


@pytest.fixture(scope="module")
def end_effector_sine(tmp_path_factory):
    env_cfg = PlanarSineEnvConfig(operator_axes=2, render_mode=None)
    policy = EndEffectorConfig(robot="planar", modes=[["x", "y"]], linear_speed=SPEED, fps=env_cfg.fps)
    return make_interface(policy, env_cfg, tmp_path_factory.mktemp("ee") / "interface"), env_cfg


@pytest.mark.parametrize("min_speed, expected", [(0.9 * SPEED, 1.0), (1.5 * SPEED, 0.0)])
def test_an_end_effector_stick_has_authority_in_every_band(
    sine_dataset, end_effector_sine, min_speed, expected
):
    # The stick moves the tip at SPEED per axis wherever the arm is, so the best grid input's goal-ward
    # speed lies between SPEED (goal along an axis) and √2·SPEED (along a diagonal) in every band (a
    # little outside: the interface linearizes the arm's kinematics over one step).
    checkpoint, env_cfg = end_effector_sine
    states = load_columns(sine_dataset, ["observation.state"])["observation.state"].double().numpy()
    result = measure_authority(
        checkpoint, env_cfg, states, episode_indices(sine_dataset), per_band=8, min_speed=min_speed, layouts=2
    )
    bands = result.bands()
    assert len(bands) == len(result.edges) - 1 and all(band["states"] == 8 for band in bands)
    assert result.novelty[-1] > 0 and max(result.novelty) > 2 * result.threshold  # past the threshold
    assert [band["fraction"] for band in bands] == [expected] * len(bands)
    speeds = result.speeds[np.isfinite(result.speeds)]
    assert speeds.min() > 0.9 * SPEED and speeds.max() < 1.05 * np.sqrt(2) * SPEED, (
        speeds.min(),
        speeds.max(),
    )


def test_a_missing_dataset_root_is_one_line_naming_it(tmp_path):
    import subprocess
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lerobot_latent.evaluation.authority",
            "--policy_path=/nonexistent",
            "--env.type=planar_sine",
            f"--dataset_root={tmp_path / 'nope'}",
            f"--output_dir={tmp_path / 'out'}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert str(tmp_path / "nope") in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "out").exists()


def start_states(env, episodes: int = 3, rows: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Stand-in demonstrations: `episodes` perturbed start poses of the task, `rows` frames each."""
    rng = np.random.default_rng(0)
    states = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=episode)
        noise = 0.003 * rng.standard_normal((rows, 8))
        noise[:, 7] = 0.0  # the gripper's opening as it starts
        states.append(observation["agent_pos"] + noise)
    return np.concatenate(states).astype(np.float64), np.repeat(np.arange(episodes), rows)


@pytest.mark.parametrize(
    "env_type, names, options",
    [
        ("robosuite_pour", ["carry", "pour"], {"num_balls": 20}),
        ("robosuite_grasp", ["style -1 reach", "style +0 reach", "style +1 reach"], {}),
        (
            "robosuite_cook",
            ["eggs above", "eggs carry", "eggs above_bin", "flour above", "flour above_shelf"]
            + ["apple above", "apple above_bowl"],
            {},
        ),
    ],
)
def test_robosuite_goals_are_the_operator_views_sub_goals(env_type, names, options, tmp_path):
    from lerobot.envs.configs import EnvConfig

    env_cfg = EnvConfig.get_choice_class(env_type)(
        operator_axes=2, render_mode=None, start_noise=0.05, **options
    )
    env = env_cfg.make_env().unwrapped
    rng = np.random.default_rng(0)
    try:
        states, episodes = start_states(env)
        observation, info = env.reset(seed=5)
        goals = env_cfg.make_view().authority_goals(env, info, rng, 3)
        assert list(goals) == names
        seen = {name: view.observe(env, observation, info) for name, view in goals.items()}
        # What the simulated operator's own view wants: the episode's first sub-goal (Cook: each object's
        # reach as its plan comes to it; Pour: the pouring tilt once carried; Grasp: each style's reach).
        wanted = {}
        if env_type == "robosuite_grasp":
            for name, style in zip(names, (-1.0, 0.0, 1.0), strict=True):
                view = env_cfg.make_view()
                view.reset(env, {**info, "goal": np.array([style])}, rng)
                wanted[name] = view.observe(env, observation, info)
        else:
            view = env_cfg.make_view()
            view.reset(env, info, rng)
            wanted[names[0]] = view.observe(env, observation, info)
            if env_type == "robosuite_pour":
                view.phase = "pour"
                wanted["pour"] = view.observe(env, observation, info)
            for name in ("flour", "apple") if env_type == "robosuite_cook" else ():
                view.step_index = view.plan.index((name, "above"))
                wanted[f"{name} above"] = view.observe(env, observation, info)
        for name, operator in wanted.items():
            np.testing.assert_allclose(seen[name].target, operator.target, err_msg=name)
            assert seen[name].tolerance == operator.tolerance
        assert all(np.isfinite(view.target).all() for view in seen.values())
    finally:
        env.close()
    env_cfg.num_modes = 1
    checkpoint = make_interface(EndEffectorConfig(modes=[["x", "y"]]), env_cfg, tmp_path / "interface")
    result = measure_authority(checkpoint, env_cfg, states, episodes, per_band=3, grid=3, layouts=1)
    assert result.goals == names and result.speeds.shape == (len(result.novelty), len(names))
    assert np.isfinite(result.speeds).any()
    assert np.all(np.isfinite(result.speeds) | np.isnan(result.speeds))
    fractions = [band["fraction"] for band in result.bands() if band["pairs"]]
    assert fractions and all(0.0 <= value <= 1.0 for value in fractions)


def test_feed_goals_are_the_three_morsels():
    from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
    from robosuite_tasks.feed import FOODS

    env_cfg = RobosuiteFeedConfig(operator_axes=2, render_mode=None)
    env = env_cfg.make_env().unwrapped
    try:
        observation, info = env.reset(seed=3)
        chosen = env.task_env.goal_index
        goals = env_cfg.make_view().authority_goals(env, info, np.random.default_rng(0), 3)
        assert list(goals) == list(FOODS) and env.task_env.goal_index == chosen
        for index, view in enumerate(goals.values()):
            target = view.observe(env, observation, info).target
            np.testing.assert_allclose(target[:2], env.task_env.morsel_positions()[index][:2])
    finally:
        env.close()


def test_a_task_whose_view_declares_no_goals_is_refused_naming_it():
    from lerobot_latent.evaluation.authority import goal_views
    from lerobot_latent.foundations.operator_contract import TaskView

    class NoGoals(TaskView):
        reset = observe = end_effector = None

    class Task:
        type = "some_task"

        def make_view(self):
            return NoGoals()

    with pytest.raises(ValueError, match="--env.type=some_task declares no goals"):
        goal_views(Task(), None, {}, 3, np.random.default_rng(0))
