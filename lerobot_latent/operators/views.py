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
| Grasp | the intended style (`info["goal"]`) | grip point, pitch, opening | pre-grasp, grasp, close, lift |

Planar goals are drawn from the wrapper's goal generator (seeded by `reset(seed=...)`) and never closer to
the start than three tolerances; planar success is the goal reached within its tolerance. The robosuite
tasks keep their own goal and success check (`info["is_success"]`).

Pour has three phases. *Carry*: the lip to `POUR_HEIGHT` above the bowl's rim, cup upright.
*Pour*: keep the lip there and tilt towards `POUR_TILT`, until the fraction that has left the cup reaches
the requested one. *Level*: straighten the cup (the final sub-goal). The tilt enters the view scaled by
`TILT_SCALE` (m per rad), so that one tolerance (2 cm) is about 0.2 rad of tilt.

Grasp has four sub-goals, the same for every interface, all from the intended style's grasp point and
hand pitch on the object as it stands now (`Grasp.grasp_target`). *Reach*: the grip point (between the
finger pads) `GRASP_STANDOFF` back from the grasp point along the style's approach axis, the hand at the
style's pitch, fingers open. *Approach*: onto the grasp point. *Close*: stay there and want the fingers
closed (`OperatorView.gripper = +1`), until they hold the object (`info["grasped"]`, for
`GRASP_SETTLE_S`: a finger brushing it is no grasp yet). *Lift*: the grip point `GRASP_LIFT` above
where the grasp closed; it becomes the final sub-goal once the person has seen it held up there for
the task's `hold_time` (the task asks for a lift that lasts). Losing the object (for `GRASP_SETTLE_S`)
sends the person back to *approach* with the fingers wanted open. The view's position is the grip
point, the hand's pitch scaled by `TILT_SCALE` and the finger opening scaled by `OPENING_SCALE`, so
that a latent interface whose stick closes the fingers is seen doing so; while the fingers hold the
object the person wants no other opening than the one they see.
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
#: Grasp: pre-grasp distance back from the grasp point (m, the middle of the demonstrations' 7-10 cm),
#: lift above the grasp point (m, the demonstrations lift 13-16 cm; the task needs 10), the finger
#: opening's scale in the view (m per m of opening), and the tolerances of the pre-grasp, grasp and lift
#: sub-goals (m; the grasp one within the style tolerance's 1.4-2.5 cm of height on every object).
GRASP_STANDOFF, GRASP_LIFT, OPENING_SCALE = 0.085, 0.13, 0.5
#: Grasp: the finger opening of the open Panda gripper (m), what the person wants before closing, and
#: how long the fingers must be seen holding (or have lost) the object before the person believes it, s.
OPEN_OPENING, GRASP_SETTLE_S = 0.08, 0.25
GRASP_REACH_TOLERANCE, GRASP_TOLERANCE, GRASP_LIFT_TOLERANCE = 0.02, 0.01, 0.02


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

    def position(self, env: gym.Env) -> np.ndarray:
        """The task-space position the person watches (default: the end effector)."""
        return self.end_effector(env)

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
        tip = self.end_effector(env)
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
        task = env.task_env
        lip = self.end_effector(env)
        tilt = float(np.arccos(np.clip(task.cup_pose()[1][2, 2], -1.0, 1.0)))
        position = np.append(lip, TILT_SCALE * tilt)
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

    def end_effector(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        return task.site_pose(task.lip_site)[0]


class GraspView(TaskView):
    """The grip point, hand pitch and finger opening through the reach, approach, close and lift
    sub-goals of the intended style (module docstring)."""

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        task = env.task_env
        self.style = float(np.asarray(info["goal"]).reshape(-1)[0])
        self.hold_steps = int(round(task.hold_time * task.control_freq))
        self.settle_steps = max(1, int(round(GRASP_SETTLE_S * task.control_freq)))
        self.phase, self.held, self.contact = "reach", 0, 0
        return np.asarray(info["goal"], dtype=np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        task = env.task_env
        grip, rotation = task.site_pose(task.grip_site)
        pitch = float(np.arcsin(np.clip(-rotation[2, 2], -1.0, 1.0)))  # the approach axis below horizontal
        opening = float(task.gripper_opening())
        position = np.concatenate([grip, [TILT_SCALE * pitch, OPENING_SCALE * opening]])
        grasp, style_pitch = task.grasp_target(self.style)
        approach_axis = np.array([0.0, np.cos(style_pitch), -np.sin(style_pitch)])
        pose = {"reach": grasp - GRASP_STANDOFF * approach_axis, "approach": grasp, "close": grasp}
        # Consecutive steps with (positive) or without (negative) both fingers on the object.
        if bool(info["grasped"]):
            self.contact = max(self.contact, 0) + 1
        else:
            self.contact = min(self.contact, 0) - 1

        def distance(phase: str) -> float:
            return float(np.linalg.norm(position[:4] - np.append(pose[phase], TILT_SCALE * style_pitch)))

        if self.phase == "reach" and distance("reach") <= GRASP_REACH_TOLERANCE:
            self.phase = "approach"
        if self.phase == "approach" and distance("approach") <= GRASP_TOLERANCE:
            self.phase = "close"
        if self.phase == "close" and self.contact >= self.settle_steps:
            self.phase, self.lift_target = "lift", grasp + [0.0, 0.0, GRASP_LIFT]
        elif self.phase == "lift" and self.contact <= -self.settle_steps:
            self.phase, self.held = "approach", 0
        if self.phase == "lift":
            pose["lift"] = self.lift_target
            self.held = self.held + 1 if distance("lift") <= GRASP_LIFT_TOLERANCE else 0
        wanted = {"reach": OPEN_OPENING, "approach": OPEN_OPENING, "close": 0.0}.get(self.phase, opening)
        tolerance = {"reach": GRASP_REACH_TOLERANCE, "lift": GRASP_LIFT_TOLERANCE}.get(
            self.phase, GRASP_TOLERANCE
        )
        return OperatorView(
            position=position,
            target=np.concatenate([pose[self.phase], [TILT_SCALE * style_pitch, OPENING_SCALE * wanted]]),
            tolerance=tolerance,
            final=self.phase == "lift" and self.held >= self.hold_steps,
            gripper=1.0 if self.phase in ("close", "lift") else -1.0,
        )

    def end_effector(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        return task.site_pose(task.grip_site)[0]


#: Planar env classes and robosuite task classes (by name) -> their view.
VIEWS: dict[str, type[TaskView]] = {
    "PlanarSineEnv": SineView,
    "PlanarRotateEnv": RotateView,
    "PlanarCircleEnv": CircleView,
    "PlanarReachEnv": ReachView,
    "Feed": FeedView,
    "Pour": PourView,
    "Grasp": GraspView,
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
