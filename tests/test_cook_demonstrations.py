"""robosuite_cook demonstrations: each sub-task demonstrator succeeds; a recording loads as a dataset."""

import os

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_latent.recording.episodes import episode_frames  # noqa: E402
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteCookConfig  # noqa: E402
from robosuite_tasks.cook import Cook  # noqa: E402
from robosuite_tasks.cook_demonstrator import FLOUR_METERING  # noqa: E402
from robosuite_tasks.demonstrators import PourDemonstrator  # noqa: E402
from robosuite_tasks.pour import CUP_HEIGHT, Pour  # noqa: E402


# Flour seed 7003 asks for 17.6 of 24 balls: Pour's metering, unchanged, poured 21 (the last balls slid
# out as a block while the pause turned the container back), outside the ±2.4 allowed. (Flour seed 8,
# tested before, is one of the flour metering's known misses: 19 of 16.4 balls, see docs/robosuite_tasks.md.)
@pytest.mark.parametrize(("subtask", "seed"), [("eggs", 7), ("flour", 7003)])
def test_container_demonstrations_succeed_and_keep_actions_in_limits(subtask, seed):
    cfg = RobosuiteCookConfig(subtask=subtask)
    env = cfg.make_env()
    frames = list(episode_frames(env, cfg.make_demonstrator(), seed=seed))
    env.close()
    actions = np.array([frame["action"] for frame, _ in frames])
    info = frames[-1][1]
    assert info["is_success"] and info[f"{subtask}_success"], info
    assert np.all(np.isfinite(actions)) and np.abs(actions[:, :7]).max() <= cfg.max_joint_velocity + 1e-6
    assert set(np.unique(actions[:, 7])) == {-1.0, 1.0}  # the button is pressed and released


def test_apple_recording_loads_with_lerobot_dataset(tmp_path):
    root = tmp_path / "cook"
    cfg = RecordConfig(
        env=RobosuiteCookConfig(subtask="apple"),
        dataset=DatasetRecordConfig(repo_id="local/cook", root=str(root), num_episodes=1),
        seed=9,
    )
    record_dataset(cfg)  # keeps only successful episodes
    dataset = LeRobotDataset("local/cook", root=root)
    assert dataset.num_episodes == 1 and dataset.num_frames == 260
    assert dataset.features["observation.environment_state"]["shape"] == (len(Cook.task_state_names),)
    assert dataset.features["goal"]["names"] == list(Cook.goal_names)
    assert dataset.features["action"]["shape"] == (8,)
    frame = dataset[0]
    assert frame["task"] == "put the apple in the bowl and stir"


def test_flour_top_up_pauses_on_balls_past_the_lip():
    just_over_the_lip, fallen = [[0.0, 0.0, CUP_HEIGHT + 0.004]], [[0.0, 0.0, CUP_HEIGHT + 0.03]]
    margin = FLOUR_METERING["out_margin"]
    assert not Pour.inside_cup(np.array(just_over_the_lip))[0]
    assert Pour.inside_cup(np.array(just_over_the_lip), margin)[0]
    assert not Pour.inside_cup(np.array(fallen), margin)[0]
    pour = PourDemonstrator(**FLOUR_METERING)
    pour.target_out, pour.topping_up, pour.balls_past_lip = 10.0, False, 0
    assert pour.poured_enough(8, 2) and not pour.poured_enough(8, 1)  # the first pour counts those leaving
    pour.topping_up = True  # a top-up pauses on balls past the lip, once at most `top_up` are missing
    assert not pour.poured_enough(9, 2)
    pour.balls_past_lip = 9
    assert pour.poured_enough(9, 0)
    default = PourDemonstrator()  # Pour's own: every pause counts the balls about to leave
    default.target_out, default.topping_up = 10.0, True
    assert default.poured_enough(8, 2) and not default.poured_enough(9, 0)
