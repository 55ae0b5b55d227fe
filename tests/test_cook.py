"""robosuite_cook: scene, observations, grasp assist and every success check (with failures it rejects)."""

import os

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import robosuite  # noqa: E402

import robosuite_tasks  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteCookConfig  # noqa: E402
from robosuite_tasks.cook import APPLE_RADIUS, SHELF_CENTER, Cook  # noqa: E402
from robosuite_tasks.pour import CUP_BOTTOM  # noqa: E402

CHECKS = {
    "eggs_poured_fraction",
    "eggs_spilled_fraction",
    "eggs_in_bin",
    "flour_poured_fraction",
    "flour_spilled_fraction",
    "flour_pour_error",
    "flour_on_shelf",
    "flour_upright",
    "flour_return_error",
    "apple_in_bowl",
    "stir_passes",
    "held_object",
    "eggs_held",
    "flour_held",
    "apple_held",
    "eggs_poured",
    "flour_metered",
    "apple_stirred",
    "eggs_success",
    "flour_success",
    "apple_success",
    "recipe_success",
}
UPRIGHT, UPSIDE_DOWN = (1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def env():
    env = RobosuiteCookConfig(subtask="recipe", episode_length=6).make_env()
    yield env
    env.close()


@pytest.fixture
def cook(env) -> Cook:
    env.reset(seed=1)
    return env.unwrapped.task_env


def place(cook: Cook, joint: str, position, quat=UPRIGHT) -> None:
    cook.sim.data.set_joint_qpos(joint, np.array([*position, *quat]))
    cook.sim.forward()


def move_balls(cook: Cook, name: str, count: int, center) -> None:
    """Put the first `count` balls of a container in a small grid around `center` (resting height)."""
    for i, ball in enumerate(cook.balls[name][:count]):
        offset = 0.013 * np.array([i % 4 - 1.5, i // 4 % 4 - 1.5, i // 16])
        for joint, value in zip(ball.joints, np.asarray(center) + offset, strict=True):
            cook.sim.data.set_joint_qpos(joint, value)
    cook.sim.forward()


def in_bowl_point(cook: Cook) -> np.ndarray:
    return cook.bowl_position() + [0.0, 0.0, 0.012]


def test_cook_is_registered_and_steps_headless_with_every_check_in_info(env):
    assert "Cook" in robosuite_tasks.available_tasks() and "robosuite_tasks/Cook-v0" in gym.registry
    observation, info = env.reset(seed=3)
    assert set(observation) == {"agent_pos", "environment_state"}
    assert observation["environment_state"].shape == (24,) == (len(Cook.task_state_names),)
    assert info["goal"].shape == (len(Cook.goal_names),) and info["task"].startswith("apple pie")
    for step in range(6):
        observation, _, terminated, truncated, info = env.step(env.action_space.sample() * 0.1)
        assert set(info) >= CHECKS and isinstance(info["is_success"], bool)
        assert truncated == (step == 5) and not terminated
    # The hidden goal (bowl, bin, flour fraction and return place) is in info only.
    assert not np.isin(info["goal"][4:], observation["environment_state"]).any()


def test_unknown_subtask_lists_the_valid_ones():
    with pytest.raises(ValueError, match="--env.subtask='pie'.*eggs, flour, apple, recipe"):
        RobosuiteCookConfig(subtask="pie")
    with pytest.raises(ValueError, match="subtask 'pie'.*eggs, flour, apple, recipe"):
        robosuite.make("Cook", subtask="pie")


def test_subtask_sets_the_episode_length_and_is_success():
    assert RobosuiteCookConfig(subtask="apple").episode_length == 260
    assert RobosuiteCookConfig(subtask="eggs", episode_length=30).episode_length == 30


def test_bad_action_is_refused_before_the_simulation_is_touched(env, cook):
    before = cook.sim.get_state().flatten().copy()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.r_[np.zeros(7), np.inf])
    np.testing.assert_array_equal(cook.sim.get_state().flatten(), before)


def test_rearrange_moves_bowl_and_bin_over_the_table():
    env = RobosuiteCookConfig(rearrange=True, episode_length=2).make_env()
    goals = np.array([env.reset(seed=seed)[1]["goal"][:4] for seed in range(8)])
    env.close()
    assert np.ptp(goals[:, 1]) > 0.1 and np.all(np.sign(goals[:, 1]) != np.sign(goals[:, 3]))


# --- grasp assist ---------------------------------------------------------------------------------
def close_gripper(env, steps: int = 12) -> None:
    for _ in range(steps):
        env.step(np.r_[np.zeros(7), 1.0])


def test_grasp_assist_engages_only_on_fingers_closed_around_the_object(env, cook):
    grip = cook.site_pose(cook.grip_site)[0]
    # Apple far from the fingers: they close on air, nothing is held.
    close_gripper(env)
    assert cook.held == -1 and not cook.grasp_conditions(2)["closed_on_object"]
    env.reset(seed=1)
    place(cook, cook.apple.joints[0], grip)
    # Fingers already around the apple (it would fall during the half second the fingers take to close).
    half_width = APPLE_RADIUS + 0.0005
    cook.sim.data.qpos[cook.finger_qpos_indexes] = [half_width, -half_width]
    cook.sim.forward()
    close_gripper(env, steps=2)
    assert cook.held == 2 and all(cook.grasp_conditions(2).values())
    lifted = cook.apple_position()
    for _ in range(10):  # the hand moves up: the held apple follows
        env.step(np.r_[0.0, -0.3, 0.0, -0.3, 0.0, 0.0, 0.0, 1.0])
    assert np.linalg.norm(cook.apple_position() - lifted) > 0.02 and cook.held == 2
    env.step(np.r_[np.zeros(7), -1.0])
    assert cook.held == -1  # the open button releases at once


def test_grasp_assist_needs_the_handle_across_the_fingers(cook):
    handle = cook.grasp_point(1) - cook.container_pose("flour")[0]
    assert cook.grasp_conditions(1)["aligned"]
    turned = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))  # 90° about z: handle along the fingers
    place(cook, cook.containers["flour"].joints[0], cook.container_pose("flour")[0], turned)
    assert not cook.grasp_conditions(1)["aligned"]
    assert np.linalg.norm(handle) > 0.05


# --- success checks: a passing state and a failed one per check -----------------------------------
def test_eggs_success_needs_the_container_in_the_bin(cook):
    move_balls(cook, "eggs", 20, in_bowl_point(cook))
    eggs = cook.containers["eggs"].joints[0]
    place(cook, eggs, cook.bin_position() + [0.0, 0.0, 0.006])
    checks = cook.subtask_checks()
    assert checks["eggs_poured_fraction"] == 1.0 and checks["eggs_in_bin"] and checks["eggs_success"]
    place(cook, eggs, cook.bowl_position() + [0.0, -0.18, 0.0])  # left on the table
    checks = cook.subtask_checks()
    assert not checks["eggs_in_bin"] and not checks["eggs_success"]


def test_eggs_success_rejects_a_spill(cook):
    move_balls(cook, "eggs", 20, cook.bowl_position() + [0.0, -0.15, 0.006])  # poured beside the bowl
    place(cook, cook.containers["eggs"].joints[0], cook.bin_position() + [0.0, 0.0, 0.006])
    checks = cook.subtask_checks()
    assert checks["eggs_spilled_fraction"] == 1.0 and not checks["eggs_success"]


def flour_poured_and_returned(cook: Cook, quat) -> dict:
    poured = round(cook.flour_fraction * cook.num_balls["flour"])
    move_balls(cook, "flour", poured, in_bowl_point(cook))
    spot = [SHELF_CENTER[0], cook.return_y, cook.shelf_top + (0 if quat == UPRIGHT else 0.065)]
    place(cook, cook.containers["flour"].joints[0], spot, quat)
    # The balls left in the container stay inside it.
    for ball in cook.balls["flour"][poured:]:
        position, rotation = cook.container_pose("flour")
        for joint, value in zip(ball.joints, position + rotation @ [0, 0, CUP_BOTTOM + 0.01], strict=True):
            cook.sim.data.set_joint_qpos(joint, value)
    cook.sim.forward()
    return cook.subtask_checks()


def test_flour_success_needs_it_back_on_the_shelf_upright(cook):
    checks = flour_poured_and_returned(cook, UPRIGHT)
    assert checks["flour_on_shelf"] and checks["flour_upright"] and checks["flour_success"], checks
    checks = flour_poured_and_returned(cook, UPSIDE_DOWN)
    assert not checks["flour_upright"] and not checks["flour_success"]


def test_flour_success_rejects_the_wrong_place_and_amount(cook):
    flour_poured_and_returned(cook, UPRIGHT)
    cook.return_y += 0.1  # the container stands 10 cm from where the user wanted it
    checks = cook.subtask_checks()
    assert checks["flour_return_error"] > 0.09 and not checks["flour_success"]
    cook.return_y -= 0.1
    cook.flour_fraction = min(cook.flour_fraction + 0.25, 0.99)
    move_balls(cook, "flour", 0, in_bowl_point(cook))
    checks = cook.subtask_checks()
    assert checks["flour_pour_error"] > 0.1 and not checks["flour_success"]


def test_flour_held_over_the_shelf_is_not_returned(cook):
    flour_poured_and_returned(cook, UPRIGHT)
    cook.held = 1
    checks = cook.subtask_checks()
    assert not checks["flour_success"] and checks["flour_held"] and not checks["eggs_held"]


def test_milestones_follow_their_checks(cook):
    checks = flour_poured_and_returned(cook, UPRIGHT)
    assert checks["flour_metered"] and not checks["eggs_poured"]
    cook.flour_fraction = min(cook.flour_fraction + 0.25, 0.99)
    assert not cook.subtask_checks()["flour_metered"]
    move_balls(cook, "eggs", 20, in_bowl_point(cook))
    cook.stir_angle = 2.1 * 2 * np.pi
    checks = cook.subtask_checks()
    assert checks["eggs_poured"] and checks["apple_stirred"]
    cook.stir_angle = 1.5 * 2 * np.pi
    assert not cook.subtask_checks()["apple_stirred"]


def test_apple_success_needs_it_in_the_bowl_and_stirred(cook):
    apple = cook.apple.joints[0]
    place(cook, apple, cook.bowl_position() + [0.0, 0.0, 0.005 + APPLE_RADIUS])
    cook.stir_angle = 2.1 * 2 * np.pi
    assert cook.subtask_checks()["apple_success"]
    place(cook, apple, cook.bowl_position() + [0.0, 0.15, APPLE_RADIUS])  # dropped beside the bowl
    checks = cook.subtask_checks()
    assert not checks["apple_in_bowl"] and not checks["apple_success"]
    place(cook, apple, cook.bowl_position() + [0.0, 0.0, 0.005 + APPLE_RADIUS])
    cook.stir_angle = 1.5 * 2 * np.pi  # in the bowl, but not stirred enough
    assert not cook.subtask_checks()["apple_success"]


def stir(cook: Cook, center, turns: float = 1.25) -> float:
    """Move the (held) apple around `center` and return the counted passes."""
    cook.held, cook.stir_angle, cook.previous_stir_angle = 2, 0.0, None
    for angle in np.linspace(0.0, 2 * np.pi * turns, 60):
        point = np.asarray(center) + [0.025 * np.cos(angle), 0.025 * np.sin(angle), 0.0]
        place(cook, cook.apple.joints[0], point)
        cook._count_stirring()
    return cook.stirred_passes


def test_stirring_counts_full_passes_inside_the_bowl_only(cook):
    inside = cook.bowl_position() + [0.0, 0.0, 0.005 + APPLE_RADIUS + 0.005]
    assert stir(cook, inside) == pytest.approx(1.25, abs=0.02)
    outside = inside + [0.0, 0.2, 0.0]
    assert stir(cook, outside) == 0.0
    above = inside + [0.0, 0.0, 0.1]  # over the bowl, but above its rim
    assert stir(cook, above) == 0.0


def test_recipe_success_needs_all_three(cook):
    cook.subtask = "recipe"
    checks = flour_poured_and_returned(cook, UPRIGHT)
    assert checks["flour_success"] and not checks["recipe_success"] and not cook._check_success()
