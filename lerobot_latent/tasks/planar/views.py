"""What a person sees of each planar task: the hidden goal and the task-space point they watch.

| task | goal (per episode) | view position | target |
|---|---|---|---|
| Sine | a point on the wave, x uniform on the wave | end effector (x, y) | the point |
| Rotate | a box angle, uniform in ±`ROTATE_GOAL_RANGE` rad | box angle (rad) | the angle |
| Circle | a point of the annulus sector (radius and angle uniform) | end effector | the point |
| Reach | a point of the task's goal region (`GoalRegion.sample`) | end effector | the point |

Goals are drawn from the operator wrapper's goal generator (seeded by `reset(seed=...)`) and never closer
to the start than three tolerances; success is the goal reached within its tolerance. Each task config
names its view (`LatentTaskConfig.make_view`).
"""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np

from lerobot_latent.foundations.operator_contract import OperatorView, TaskView

#: Goal tolerance of the planar tasks with an end-effector goal (link lengths are 1).
PLANAR_TOLERANCE = 0.1
#: Goal tolerance of Rotate, rad.
ROTATE_TOLERANCE = 0.05
#: Rotate's goal angles: uniform in ±this (the demonstrations reach ±0.7 rad).
ROTATE_GOAL_RANGE = 0.6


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

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView]:
        """`count` goals drawn as the operator's episodes draw theirs (`reset`)."""
        goals = {}
        for index in range(count):
            view = type(self)()
            view.reset(env, info, rng)
            goals[f"goal {index}"] = view
        return goals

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
