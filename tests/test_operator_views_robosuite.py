"""The robosuite tasks' operator views: Feed's hover point and Pour's carry → pour → level phases."""

import numpy as np

from lerobot_latent.foundations.operator_input import DONE
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig, RobosuitePourConfig
from lerobot_latent.tasks.robosuite.views import FEED_BAND_MARGIN, POUR_TILT, TILT_SCALE
from tests.scripted_operators import ScriptedOperatorConfig


def test_feed_view_hovers_above_the_intended_morsel_and_done_ends_with_the_tasks_check():
    cfg = RobosuiteFeedConfig(operator=ScriptedOperatorConfig(done_after=2), episode_length=10)
    env = cfg.make_env(with_operator=True)
    observation, info = env.reset(seed=4)
    task = env.unwrapped.task_env
    assert observation["latent"].shape == (2,) and observation["robot_state"]["buttons"].shape == (3,)
    np.testing.assert_array_equal(info["goal"], task.goal)
    np.testing.assert_allclose(info["end_effector"], task.tip_position(), atol=1e-6)
    # The target is the success region's nearest point: above the morsel, at the tip's height clipped
    # into the hover band (the tip starts above the band, so at its top).
    above, tip = task.goal_point(), task.tip_position()
    band_top = above[2] + (1 - FEED_BAND_MARGIN) * task.max_hover_height
    assert tip[2] > band_top
    np.testing.assert_allclose(info["operator_target"], [above[0], above[1], band_top], atol=1e-6)
    view = env.get_wrapper_attr("view")
    inside = above[2] + 0.5 * task.max_hover_height
    task.tip_position = lambda: np.array([above[0] + 0.01, above[1], inside])
    seen = view.observe(env.unwrapped, observation, info)
    np.testing.assert_allclose(seen.target, [above[0], above[1], inside])  # in the band: only horizontal
    del task.tip_position
    steps = [env.step(np.zeros(8, dtype=np.float32)) for _ in range(2)]
    assert [s[2] for s in steps] == [False, True]
    assert steps[-1][0]["buttons"][DONE] == 1.0
    assert steps[-1][4]["is_success"] == task._check_success() is False
    env.close()


def test_pour_view_phases_carry_then_pour_then_level():
    cfg = RobosuitePourConfig(operator=ScriptedOperatorConfig(), episode_length=10)
    env = cfg.make_env(with_operator=True)
    observation, info = env.reset(seed=2)
    task, view = env.unwrapped.task_env, env.get_wrapper_attr("view")
    start = view.observe(env.unwrapped, observation, info)
    assert view.phase == "carry" and not start.final and start.target[3] == 0.0
    assert start.target[2] > task.bowl_position()[2] and abs(start.position[3]) < 0.05  # cup upright
    view.above = view.end_effector(env.unwrapped)  # the lip has arrived above the bowl
    pouring = view.observe(env.unwrapped, observation, info)
    assert view.phase == "pour" and not pouring.final
    np.testing.assert_allclose(pouring.target[3], TILT_SCALE * POUR_TILT)
    still = view.observe(env.unwrapped, observation, {**info, "cup_fraction": 1.0 - task.fraction / 2})
    assert view.phase == "pour" and not still.final
    level = view.observe(env.unwrapped, observation, {**info, "cup_fraction": 1.0 - task.fraction})
    assert view.phase == "level" and level.final and level.target[3] == 0.0
    env.close()


def test_pour_through_lerobot_make_env_has_the_time_limit_and_renders_frames():
    from lerobot.envs.factory import make_env

    cfg = RobosuitePourConfig(operator=ScriptedOperatorConfig(), episode_length=6, image_size=64)
    vec = make_env(cfg, n_envs=1)[cfg.type][0]
    vec.reset(seed=[0])
    assert vec.call("_max_episode_steps") == (6,)
    frame = vec.envs[0].render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    vec.close()
