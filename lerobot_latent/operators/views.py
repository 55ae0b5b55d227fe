"""What a person sees of each task: the hidden goal and the task-space view an operator watches.

One small class per task, all in this module. A view is made per env instance (`task_view`), chooses or
reads the episode's goal at `reset`, and turns every observation into an `OperatorView`:

| task | goal (per episode) | view position | target |
|---|---|---|---|
| Sine | a point on the wave, x uniform on the wave | end effector (x, y) | the point |
| Rotate | a box angle, uniform in ±`ROTATE_GOAL_RANGE` rad | box angle (rad) | the angle |
| Circle | a point of the annulus sector (radius and angle uniform) | end effector | the point |
| Reach | a point of the task's goal region (`GoalRegion.sample`) | end effector | the point |
| Feed | the intended morsel (`info["goal"]`) | fork tip | nearest point of the region above it |
| Pour | the env's bowl and fraction (`info["goal"]`) | lip (x, y, z) and tilt | carry, pour, level |

Planar goals are drawn from the wrapper's goal generator (seeded by `reset(seed=...)`) and never closer to
the start than three tolerances; planar success is the goal reached within its tolerance. The robosuite
tasks keep their own goal and success check (`info["is_success"]`).

Pour has three phases. *Carry*: the lip to `POUR_HEIGHT` above the bowl's rim, cup upright.
*Pour*: keep the lip there and tilt towards `POUR_TILT`, until the fraction that has left the cup reaches
the requested one. *Level*: straighten the cup (the final sub-goal). The tilt enters the view scaled by
`TILT_SCALE` (m per rad), so that one tolerance (2 cm) is about 0.2 rad of tilt.
"""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np

from lerobot_latent.operators.base import OperatorView

#: Goal tolerance of the planar tasks with an end-effector goal (link lengths are 1).
PLANAR_TOLERANCE = 0.1
#: Goal tolerance of Rotate, rad.
ROTATE_TOLERANCE = 0.05
#: Rotate's goal angles: uniform in ±this (the demonstrations reach ±0.7 rad).
ROTATE_GOAL_RANGE = 0.6
#: Feed: how far inside the hover band's ends (as a fraction of its height) the target stays.
FEED_BAND_MARGIN = 0.2
#: Pour: lip height above the bowl's rim while pouring (m), pouring tilt (rad), tilt scale (m/rad),
#: position tolerance (m) and the tilt within which the cup counts as level (rad).
POUR_HEIGHT, POUR_TILT, TILT_SCALE, POUR_TOLERANCE, LEVEL_TILT = 0.045, 1.6, 0.1, 0.02, 0.15


class TaskView(abc.ABC):
    """How a person sees one task: the episode's goal, the task-space view and the success check."""

    @abc.abstractmethod
    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        """Choose (planar) or read (robosuite) the episode's goal, once the env has been reset."""

    @abc.abstractmethod
    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        """What the person sees now."""

    @abc.abstractmethod
    def end_effector(self, env: gym.Env) -> np.ndarray:
        """The point whose path is the trajectory (planar end effector, box center, fork tip, lip)."""

    def position(self, env: gym.Env) -> np.ndarray:
        """`OperatorView.position` in the env's current state (default: the end effector); the expert's
        oracle reads it with the arm moved by a candidate action."""
        return self.end_effector(env)

    def success(self, view: OperatorView, info: dict[str, Any]) -> bool:
        """Whether the episode counts as a success now (default: the task's own check)."""
        return bool(info["is_success"])


class PlanarGoalView(TaskView):
    """A planar task whose goal is a point (or angle) the person wants the task-space position to reach."""

    tolerance = PLANAR_TOLERANCE

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        start = self.position(env)
        while True:
            goal = np.asarray(self.sample_goal(env, rng), dtype=np.float64)
            if np.linalg.norm(goal - start) >= 3 * self.tolerance:
                self.goal = goal
                return goal.astype(np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        return OperatorView(position=self.position(env), target=self.goal.copy(), tolerance=self.tolerance)

    def success(self, view: OperatorView, info: dict[str, Any]) -> bool:
        return bool(np.linalg.norm(view.position - view.target) <= view.tolerance)

    def end_effector(self, env: gym.Env) -> np.ndarray:
        return np.asarray(env.end_effectors()[0], dtype=np.float64)

    @abc.abstractmethod
    def sample_goal(self, env: gym.Env, rng: np.random.Generator) -> np.ndarray:
        """One candidate goal."""


class SineView(PlanarGoalView):
    def sample_goal(self, env: gym.Env, rng: np.random.Generator) -> np.ndarray:
        return env.wave.point(rng.uniform(env.wave.x_min, env.wave.x_max))


class CircleView(PlanarGoalView):
    def sample_goal(self, env: gym.Env, rng: np.random.Generator) -> np.ndarray:
        a, margin = env.annulus, 0.1
        return a.point(rng.uniform(a.r_min, a.r_max), rng.uniform(a.angle_min + margin, a.angle_max - margin))


class ReachView(PlanarGoalView):
    def sample_goal(self, env: gym.Env, rng: np.random.Generator) -> np.ndarray:
        return env.region.sample(rng)


class RotateView(PlanarGoalView):
    tolerance = ROTATE_TOLERANCE

    def sample_goal(self, env: gym.Env, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(-ROTATE_GOAL_RANGE, ROTATE_GOAL_RANGE)])

    def position(self, env: gym.Env) -> np.ndarray:
        return np.array([float(env.box_pose()[1])])

    def end_effector(self, env: gym.Env) -> np.ndarray:
        return np.asarray(env.box_pose()[0], dtype=np.float64)


class FeedView(TaskView):
    """The fork tip, and the nearest point of the task's success region above the intended morsel.

    The person wants the fork *directly above* the morsel (within the success radius horizontally, and
    anywhere in the hover band, as `Feed._check_success` asks), not at one point: the target is the
    point above the morsel at the tip's own height, clipped into the band (`FEED_BAND_MARGIN` inside its
    ends), so the distance the person judges is the distance to the region.
    """

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        task = env.task_env
        self.above = task.goal_point()
        margin = FEED_BAND_MARGIN * task.max_hover_height
        self.band = (self.above[2] + margin, self.above[2] + task.max_hover_height - margin)
        self.tolerance = float(task.success_radius)
        return np.asarray(info["goal"], dtype=np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        tip = self.position(env)
        target = np.array([self.above[0], self.above[1], np.clip(tip[2], *self.band)])
        return OperatorView(position=tip, target=target, tolerance=self.tolerance)

    def end_effector(self, env: gym.Env) -> np.ndarray:
        return env.task_env.tip_position()


class PourView(TaskView):
    """The lip and the cup's tilt through the carry, pour and level phases (module docstring)."""

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        from robosuite_tasks.pour import BOWL_HEIGHT

        task = env.task_env
        self.above = task.bowl_position() + [0.0, 0.0, BOWL_HEIGHT + POUR_HEIGHT]
        self.fraction = float(task.fraction)
        self.phase = "carry"
        return np.asarray(info["goal"], dtype=np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        position = self.position(env)
        lip = position[:3]
        if self.phase == "carry" and np.linalg.norm(lip - self.above) <= POUR_TOLERANCE:
            self.phase = "pour"
        if self.phase == "pour" and 1.0 - info["cup_fraction"] >= self.fraction:
            self.phase = "level"
        target_tilt = POUR_TILT if self.phase == "pour" else 0.0
        tolerance = TILT_SCALE * LEVEL_TILT if self.phase == "level" else POUR_TOLERANCE
        return OperatorView(
            position=position,
            target=np.append(self.above, TILT_SCALE * target_tilt),
            tolerance=tolerance,
            final=self.phase == "level",
        )

    def position(self, env: gym.Env) -> np.ndarray:
        """The lip and the cup's tilt (scaled by `TILT_SCALE`)."""
        tilt = float(np.arccos(np.clip(env.task_env.cup_pose()[1][2, 2], -1.0, 1.0)))
        return np.append(self.end_effector(env), TILT_SCALE * tilt)

    def end_effector(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        return task.site_pose(task.lip_site)[0]


#: Planar env classes and robosuite task classes (by name) -> their view.
VIEWS: dict[str, type[TaskView]] = {
    "PlanarSineEnv": SineView,
    "PlanarRotateEnv": RotateView,
    "PlanarCircleEnv": CircleView,
    "PlanarReachEnv": ReachView,
    "Feed": FeedView,
    "Pour": PourView,
}


def task_view(env: gym.Env) -> TaskView:
    """A new view of the (unwrapped) task env; robosuite tasks are looked up by their task class."""
    name = type(getattr(env, "task_env", env)).__name__
    if name not in VIEWS:
        raise ValueError(
            f"No operator view for task {name!r}: add one to lerobot_latent.operators.views.VIEWS "
            f"(known: {sorted(VIEWS)}), or evaluate without an operator (--env.operator.type=none)."
        )
    return VIEWS[name]()
