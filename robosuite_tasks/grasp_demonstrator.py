"""Scripted "kinesthetic" demonstrator of the Grasp task: reach, descend onto the grasp, close, lift, hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_tasks.control import PoseTracker, Reach, bent_reach, minimum_jerk
from robosuite_tasks.descriptions import TaskDemonstrator
from robosuite_tasks.grasp import Grasp
from robosuite_tasks.grasping import GRIPPER_CLOSE, GRIPPER_OPEN


def hand_rotation(side: np.ndarray, pitch: float) -> np.ndarray:
    """The horizontal hand orientation `side` (approach axis +y) pitched down by `pitch` (rad) about the
    world x axis (the fingers' closing axis), so that the approach axis turns from +y towards -z."""
    return Rotation.from_rotvec([-pitch, 0.0, 0.0]).as_matrix() @ side


@dataclass(frozen=True)
class Segment:
    """One phase of the demonstration: the grip point's path, the hand's rotation (from `start`, turned
    by the world-frame rotation vector `turn` along the path's minimum-jerk profile), and the gripper
    button."""

    path: Reach
    start: np.ndarray
    turn: np.ndarray
    gripper: float

    def rotation(self, progress: float) -> np.ndarray:
        """The hand's rotation matrix at `progress` ∈ [0, 1] of the turn."""
        return Rotation.from_rotvec(progress * self.turn).as_matrix() @ self.start


class GraspDemonstrator(TaskDemonstrator):
    """Grasps the object at the episode's style and lifts it, as a person guiding the arm would.

    From the home pose a bent, warped minimum-jerk reach (`bent_reach`) brings the grip point
    to a pre-grasp `standoff` back from the style's grasp point along the hand's approach axis, while the
    hand turns to the style's pitch; a straight minimum-jerk approach moves it onto the grasp point; the
    gripper button closes for `close_time`; a minimum-jerk lift raises the object by `lift_range`; the
    hand then holds still. Durations, bends and the lift are drawn per episode, so the demonstrations
    cover the style spectrum continuously with varied motions.

    Args:
        reach_range: Range of the reach duration, s.
        approach_range: Range of the approach duration, s.
        standoff_range: Range of the pre-grasp distance from the grasp point, m.
        close_time: Time the fingers get to close before the lift, s.
        lift_duration_range: Range of the lift duration, s.
        lift_range: Range of the lift height, m.
        max_arc: Largest upward bend of the reach, m.
        lateral_spread: Standard deviation of the sideways bend of the reach, m.
        max_warp: Largest speed-profile warp of the reach (see `Reach`).
    """

    task_class = Grasp

    def __init__(
        self,
        reach_range: tuple[float, float] = (1.3, 1.8),
        approach_range: tuple[float, float] = (0.6, 0.8),
        standoff_range: tuple[float, float] = (0.07, 0.1),
        close_time: float = 0.4,
        lift_duration_range: tuple[float, float] = (0.8, 1.0),
        lift_range: tuple[float, float] = (0.13, 0.16),
        max_arc: float = 0.04,
        lateral_spread: float = 0.015,
        max_warp: float = 0.3,
    ):
        self.reach_range = reach_range
        self.approach_range = approach_range
        self.standoff_range = standoff_range
        self.close_time = close_time
        self.lift_duration_range = lift_duration_range
        self.lift_range = lift_range
        self.max_arc = max_arc
        self.lateral_spread = lateral_spread
        self.max_warp = max_warp

    def plan_episode(self, rng: np.random.Generator) -> None:
        self.tracker = PoseTracker(self.env.grip_site, self.env.home_qpos, self.env.max_joint_velocity)
        self.segments = self.plan(rng)
        self.t = 0.0

    def plan(self, rng: np.random.Generator) -> list[Segment]:
        """The episode's segments, from the current grip pose to the style's grasp and the lift."""
        start, side = self.env.site_pose(self.env.grip_site)
        grasp, pitch = self.env.grasp_target()
        rotation = hand_rotation(side, pitch)
        pregrasp = grasp - rng.uniform(*self.standoff_range) * rotation[:, 2]
        reach = bent_reach(
            start, pregrasp, rng, self.reach_range, self.max_arc, self.lateral_spread, self.max_warp
        )
        approach = Reach(pregrasp, (pregrasp + grasp) / 2, grasp, rng.uniform(*self.approach_range))
        close = Reach(grasp, grasp, grasp, self.close_time)
        top = grasp + [0.0, 0.0, rng.uniform(*self.lift_range)]
        lift = Reach(grasp, (grasp + top) / 2, top, rng.uniform(*self.lift_duration_range))
        turn = Rotation.from_matrix(rotation @ side.T).as_rotvec()
        still = np.zeros(3)
        return [
            Segment(reach, side, turn, GRIPPER_OPEN),
            Segment(approach, rotation, still, GRIPPER_OPEN),
            Segment(close, rotation, still, GRIPPER_CLOSE),
            Segment(lift, rotation, still, GRIPPER_CLOSE),
        ]

    def segment_at(self, t: float) -> tuple[Segment, float]:
        """The segment running at time `t` (s) and the time into it; the last one after the plan."""
        for segment in self.segments:
            if t < segment.path.duration or segment is self.segments[-1]:
                return segment, t
            t -= segment.path.duration
        raise AssertionError("unreachable")

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Grip point, hand rotation and gripper button at time `t` (s); the last pose after the plan."""
        segment, local = self.segment_at(t)
        progress = minimum_jerk(local / segment.path.duration)
        return segment.path.position(local), segment.rotation(float(progress)), segment.gripper

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        position, rotation, gripper = self.reference(self.t)
        segment, local = self.segment_at(self.t + self.dt)
        velocity = (segment.path.position(local) - position) / self.dt
        self.t += self.dt
        q_dot = self.tracker.joint_velocity(self.env, position, rotation, velocity)
        return np.append(q_dot, gripper).astype(np.float32)
