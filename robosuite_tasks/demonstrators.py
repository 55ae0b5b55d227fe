"""Scripted "kinesthetic" demonstrators of the robosuite tasks.

Each demonstrator plans a smooth, randomly varied motion of the held tool and tracks it with the MuJoCo
Jacobian (`PoseTracker`); the recorded action is the resulting arm joint-velocity command (rad/s) plus
the gripper button, which stays closed on the held tool.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lerobot_latent.tasks.base import Demonstrator, EpisodeSpec
from robosuite_tasks.assistive_env import GRIPPER_CLOSED, AssistiveEnv
from robosuite_tasks.control import PoseTracker, Reach
from robosuite_tasks.feed import Feed


def _task_env(env: gym.Env, expected: type[AssistiveEnv]) -> AssistiveEnv:
    task_env = env.unwrapped.task_env
    if not isinstance(task_env, expected):
        raise TypeError(f"This demonstrator drives {expected.__name__}, got {type(task_env).__name__}.")
    return task_env


class FeedDemonstrator(Demonstrator):
    """Reaches from the home pose to hover the fork above the intended morsel, then holds still.

    Every reach bends through a random via point (up to `max_arc` above the straight line and
    `lateral_spread` to its side), lasts a random time in `duration_range` with a warped minimum-jerk
    speed profile, and ends at a random hover point within the success region, so the demonstrations
    cover the approach paths continuously.

    Args:
        duration_range: Range of the reach duration, s.
        hover_range: Range of the final fork-tip height above the morsel's top, m.
        max_arc: Largest upward bend of the path, m.
        lateral_spread: Standard deviation of the sideways bend of the path, m.
        max_warp: Largest speed-profile warp (see `Reach`).
    """

    goal_names = Feed.goal_names

    def __init__(
        self,
        duration_range: tuple[float, float] = (1.8, 3.0),
        hover_range: tuple[float, float] = (0.012, 0.035),
        max_arc: float = 0.06,
        lateral_spread: float = 0.025,
        max_warp: float = 0.35,
    ):
        self.duration_range = duration_range
        self.hover_range = hover_range
        self.max_arc = max_arc
        self.lateral_spread = lateral_spread
        self.max_warp = max_warp

    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        self.env = _task_env(env, Feed)
        self.tracker = PoseTracker(self.env.tip_site, self.env.home_qpos, self.env.max_joint_velocity)
        start, self.rotation = self.env.site_pose(self.env.tip_site)
        end = self.env.goal_point() + [*rng.uniform(-0.004, 0.004, size=2), rng.uniform(*self.hover_range)]
        direction = (end - start)[:2] / np.linalg.norm((end - start)[:2])
        side = np.array([-direction[1], direction[0], 0.0])
        via = (start + end) / 2 + [0.0, 0.0, rng.uniform(0.0, self.max_arc)]
        via = via + side * rng.normal(0.0, self.lateral_spread)
        self.reach = Reach(
            start, via, end, rng.uniform(*self.duration_range), rng.uniform(-self.max_warp, self.max_warp)
        )
        self.t = 0.0
        self.dt = self.env.control_timestep
        return EpisodeSpec(task=info["task"], goal=np.asarray(info["goal"], dtype=np.float32))

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        position = self.reach.position(self.t)
        velocity = (self.reach.position(self.t + self.dt) - position) / self.dt
        self.t += self.dt
        q_dot = self.tracker.joint_velocity(self.env, position, self.rotation, velocity)
        return np.append(q_dot, GRIPPER_CLOSED).astype(np.float32)
