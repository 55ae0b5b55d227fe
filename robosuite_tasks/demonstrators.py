"""Scripted "kinesthetic" demonstrators of the robosuite tasks.

Each demonstrator plans a smooth, randomly varied motion of the held tool and tracks it with the MuJoCo
Jacobian (`PoseTracker`); the recorded action is the resulting arm joint-velocity command (rad/s) plus
the gripper button, which stays closed on the held tool.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_latent.tasks.base import Demonstrator, EpisodeSpec
from robosuite_tasks.assistive_env import GRIPPER_CLOSED, AssistiveEnv
from robosuite_tasks.control import PoseTracker, Reach
from robosuite_tasks.feed import Feed
from robosuite_tasks.pour import BOWL_HEIGHT, Pour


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


def _wrist_pivot(env: AssistiveEnv, lip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Anchor and axis of the wrist's pitch joint (joint 6), the axis oriented so that a positive turn
    lowers `lip`."""
    joint_id = env.sim.model.joint_name2id(env.robots[0].robot_joints[5])
    anchor, axis = np.array(env.sim.data.xanchor[joint_id]), np.array(env.sim.data.xaxis[joint_id])
    if np.cross(axis, lip - anchor)[2] > 0:
        axis = -axis
    return anchor, axis


class PourDemonstrator(Demonstrator):
    """Carries the cup level until it is above the bowl, turns the wrist to tilt it until the requested
    share of the balls has left, then straightens it and holds still.

    The carry is a randomly bent, warped minimum-jerk reach of the hand (see `FeedDemonstrator`) to a
    random pouring point: one where the cup's lip is above the bowl once tilted by `nominal_tilt`. The
    tilt turns the hand about the wrist's pitch axis, which the arm does with its wrist joint alone; the
    tilt and straightening speeds are random too.
    Tilting stops `lead` balls before the requested count, because balls keep leaving while the cup
    straightens.

    Args:
        carry_range: Range of the carry duration, s.
        pour_height_range: Range of the lip's height above the bowl's rim while pouring, m.
        tilt_speed_range: Range of the tilting speed, rad/s.
        straighten_speed_range: Range of the straightening speed, rad/s.
        nominal_tilt: Tilt at which the lip is planned to be above the bowl's center, rad.
        max_tilt: Largest tilt, rad.
        lead: Balls still to leave when the straightening starts.
    """

    goal_names = Pour.goal_names

    def __init__(
        self,
        carry_range: tuple[float, float] = (1.8, 2.6),
        pour_height_range: tuple[float, float] = (0.06, 0.09),
        tilt_speed_range: tuple[float, float] = (0.5, 0.8),
        straighten_speed_range: tuple[float, float] = (1.0, 1.5),
        nominal_tilt: float = 1.0,
        max_tilt: float = 1.4,
        lead: float = 1.0,
    ):
        self.carry_range = carry_range
        self.pour_height_range = pour_height_range
        self.tilt_speed_range = tilt_speed_range
        self.straighten_speed_range = straighten_speed_range
        self.nominal_tilt = nominal_tilt
        self.max_tilt = max_tilt
        self.lead = lead

    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        self.env = _task_env(env, Pour)
        self.tracker = PoseTracker(self.env.grip_site, self.env.home_qpos, self.env.max_joint_velocity)
        start, self.level = self.env.site_pose(self.env.grip_site)
        lip = self.env.site_pose(self.env.lip_site)[0]
        anchor, axis = _wrist_pivot(self.env, lip)
        # Where the lip ends up, relative to the hand, after turning the wrist by the nominal tilt.
        lip_offset = anchor - start + Rotation.from_rotvec(self.nominal_tilt * axis).apply(lip - anchor)
        lip_target = self.env.bowl_position() + [
            *rng.uniform(-0.015, 0.015, size=2),
            BOWL_HEIGHT + rng.uniform(*self.pour_height_range),
        ]
        end = lip_target - lip_offset
        via = (start + end) / 2 + [*rng.normal(0.0, 0.02, size=2), rng.uniform(0.0, 0.05)]
        self.carry = Reach(start, via, end, rng.uniform(*self.carry_range), rng.uniform(-0.3, 0.3))
        self.tilt_speed = rng.uniform(*self.tilt_speed_range)
        self.straighten_speed = rng.uniform(*self.straighten_speed_range)
        self.target_out = self.env.fraction * self.env.num_balls - self.lead
        self.tilt, self.straightening, self.pivot = 0.0, False, None
        self.t = 0.0
        self.dt = self.env.control_timestep
        return EpisodeSpec(task=info["task"], goal=np.asarray(info["goal"], dtype=np.float32))

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.t < self.carry.duration:
            position = self.carry.position(self.t)
            velocity = (self.carry.position(self.t + self.dt) - position) / self.dt
            q_dot = self.tracker.joint_velocity(self.env, position, self.level, velocity)
        else:
            q_dot = self._pour()
        self.t += self.dt
        return np.append(q_dot, GRIPPER_CLOSED).astype(np.float32)

    def _pour(self) -> np.ndarray:
        """Turn the cup about the wrist's pitch axis (frozen where the carry ended) and back."""
        if self.pivot is None:
            hand = self.carry.end
            self.pivot = (*_wrist_pivot(self.env, self.env.site_pose(self.env.lip_site)[0]), hand)
        anchor, axis, hand = self.pivot
        balls_out = self.env.num_balls - self.env.ball_counts()[0]
        self.straightening = self.straightening or balls_out >= self.target_out
        if self.straightening:
            rate = -min(self.straighten_speed, self.tilt / self.dt)
        else:
            rate = min(self.tilt_speed, (self.max_tilt - self.tilt) / self.dt)
        self.tilt += rate * self.dt
        turn = Rotation.from_rotvec(self.tilt * axis)
        position = anchor + turn.apply(hand - anchor)
        velocity = rate * np.cross(axis, position - anchor)
        return self.tracker.joint_velocity(
            self.env, position, turn.as_matrix() @ self.level, velocity, rate * axis
        )
