"""What a person sees of each robosuite task: the hidden goal and the task-space view they watch.

One small class per task; each task config names its view (`LatentTaskConfig.make_view`). A view is made
per env instance, reads the episode's goal at `reset`, and turns every observation into an `OperatorView`:

| task | goal (per episode) | view position | target |
|---|---|---|---|
| Feed | the intended morsel (`info["goal"]`) | fork tip | nearest point of the region above it |
| Pour | the env's bowl and fraction (`info["goal"]`) | lip (x, y, z) and tilt | carry, pour, level |
| Cook | bowl, bin, flour fraction and place (`info["goal"]`) | pour point and hand rotation | `CookView` |
| Grasp | the intended style (`info["goal"]`) | grip point, pitch, opening | pre-grasp, grasp, close, lift |

The tasks keep their own goal and success check (`info["is_success"]`).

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

from typing import Any

import gymnasium as gym
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_latent.foundations.operator_contract import OperatorView, TaskView
from robosuite_tasks.cook import APPLE_RADIUS, BIN_HEIGHT, SHELF_CENTER, SUBTASKS
from robosuite_tasks.feed import FOODS
from robosuite_tasks.pour import BOWL_HEIGHT, CUP_BOTTOM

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

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView]:
        """The three morsels: the view of an episode whose goal is each (the task's goal is restored)."""
        task, goals, chosen = env.task_env, {}, env.task_env.goal_index
        try:
            for index, food in enumerate(FOODS):
                task.goal_index = index
                view = FeedView()
                view.reset(env, {**info, "goal": task.goal}, rng)
                goals[food] = view
        finally:
            task.goal_index = chosen
        return goals


class PourView(TaskView):
    """The lip and the cup's tilt through the carry, pour and level phases (module docstring)."""

    #: Whether the phase stays as set (a goal of `authority_goals`) instead of following the episode.
    pinned = False

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:

        task = env.task_env
        self.above = task.bowl_position() + [0.0, 0.0, BOWL_HEIGHT + POUR_HEIGHT]
        self.fraction = float(task.fraction)
        self.phase = "carry"
        return np.asarray(info["goal"], dtype=np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        position = self.position(env)
        lip = position[:3]
        if not self.pinned and self.phase == "carry" and np.linalg.norm(lip - self.above) <= POUR_TOLERANCE:
            self.phase = "pour"
        if not self.pinned and self.phase == "pour" and 1.0 - info["cup_fraction"] >= self.fraction:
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

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView]:
        """The pre-pour pose (carry: the lip above the bowl, the cup upright) and the pouring tilt there
        (pour); level has carry's target with a looser tolerance, so it is no goal of its own."""
        goals = {}
        for phase in ("carry", "pour"):
            view = PourView()
            view.reset(env, info, rng)
            view.phase, view.pinned = phase, True
            goals[phase] = view
        return goals


#: Cook: lift height after a grasp and height above a grasp point before descending onto it (m), the
#: tolerance of the descent onto a grasp point (m), how long the closed fingers may miss the object
#: before the person opens and tries again (s), the stirring circle's radius (m) and how far (rad) the
#: person's stirring target leads the apple round it, and the height the hand withdraws by (m).
COOK_LIFT, COOK_ABOVE, COOK_GRASP_TOLERANCE, COOK_REGRASP_S = 0.1, 0.08, 0.008, 2.0
COOK_STIR_RADIUS, COOK_STIR_LEAD, COOK_WITHDRAW = 0.025, 0.6, 0.12
#: Cook: the hand rotation (rad) a person lets pass without correcting it while grasping (20 degrees:
#: the grasp assist accepts 25).
COOK_GRASP_ROTATION = 0.35


class CookView(TaskView):
    """The Cook recipe as a person pursues it, one sub-goal after another, in task space.

    The person watches the *pour point*, a point fixed to the hand where a container held by its handle
    has its lip (so the same point whatever is held, and continuous over the whole recipe), and the
    hand's rotation from its home orientation (a rotation vector, scaled by `TILT_SCALE` like Pour's
    tilt). A grip goal `g` (the grip site at `g`) is the target `(g + o, r)`, with `o` the pour point's
    offset from the grip site at home. The rotation `r` the person wants is the pour's tilt while
    pouring and home when levelling; while grasping they only correct a rotation beyond
    `COOK_GRASP_ROTATION` (`r` is the current rotation, shortened to that angle); otherwise (lifting,
    carrying, placing, stirring) they have no rotation wish (`r` is the current rotation).

    Sub-goals of a container (eggs: index 0, flour: 1): above the handle (open) → onto the handle (open,
    `COOK_GRASP_TOLERANCE`) → close (until the grasp assist holds it; after `COOK_REGRASP_S` without,
    open and descend again) → lift → pour point `POUR_HEIGHT` above the bowl's rim → tilt the lip down
    by `POUR_TILT` until the fraction that left the container reaches the requested one (eggs: all
    but the `eggs_min_poured` margin halved) → level → eggs: above the bin, into the bin; flour: above
    its requested place on the shelf, onto it → open (until let go) → withdraw up. The apple: above it →
    onto it → close → lift → above the bowl → into the bowl → stir (the target leads the apple round a
    circle about the bowl's axis until `stir_passes` turns) → open → withdraw. A dropped object sends
    the person back to grasping it. `recipe` chains eggs, flour and apple; the last withdrawal is the
    final sub-goal. Success is the task's own check (`info["is_success"]`).

    Goal-ward authority's goals (`authority_goals`) are the sub-goals of `COOK_AUTHORITY_PHASES` in the
    plan: the reach above each object before its grasp, and each place a held object is carried to
    (the descents from there, the pouring and the stirring are short moves from those points). A goal
    that needs the object held takes it as held the way it is grasped (`object_goal`).
    """

    #: The (sub-task, phase) this view stays at (a goal of `authority_goals`); `None`: the plan's.
    pinned: tuple[str, str] | None = None

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:

        task = env.task_env
        self.home_rotation = task.site_pose(task.grip_site)[1]
        self.offset = cook_pour_point_offset(task)
        lip = self.offset[:2] / np.linalg.norm(self.offset[:2])
        self.pour_axis = np.cross([0.0, 0.0, 1.0], [*lip, 0.0])  # tilting about it lowers the lip
        self.plan = cook_plan(task)
        self.step_index, self.phase_steps, self.steps_per_s = 0, 0, 1.0 / task.control_timestep
        self.anchor: np.ndarray | None = None
        return np.asarray(info["goal"], dtype=np.float32)

    def end_effector(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        position, rotation = task.site_pose(task.grip_site)
        return position + rotation @ self.home_rotation.T @ self.offset

    def position(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        rotation = task.site_pose(task.grip_site)[1] @ self.home_rotation.T
        return np.append(self.end_effector(env), TILT_SCALE * Rotation.from_matrix(rotation).as_rotvec())

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        task = env.task_env
        position = self.position(env)
        if self.pinned is not None:
            target, tolerance, gripper, _ = self.sub_goal(task, *self.pinned, position, info)
            return OperatorView(position, target, tolerance, final=False, gripper=gripper)
        while True:
            name, phase = self.plan[self.step_index]
            target, tolerance, gripper, reached = self.sub_goal(task, name, phase, position, info)
            final = self.step_index == len(self.plan) - 1
            if not reached or final:
                break
            self.step_index, self.phase_steps, self.anchor = self.step_index + 1, 0, None
        self.phase_steps += 1
        return OperatorView(position, target, tolerance, final=final, gripper=gripper)

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView]:
        """One pinned view per sub-goal of `COOK_AUTHORITY_PHASES` in the plan, by "<object> <phase>";
        flour's carry is left out of a recipe (its target is the eggs' one: above the bowl)."""
        goals: dict[str, TaskView] = {}
        for name, phase in cook_plan(env.task_env):
            if phase not in COOK_AUTHORITY_PHASES or (phase == "carry" and "eggs carry" in goals):
                continue
            view = CookView()
            view.reset(env, info, rng)
            view.pinned = (name, phase)
            goals[f"{name} {phase}"] = view
        return goals

    def back_to(self, phase: str) -> None:
        """Go back to an earlier sub-goal of the current sub-task (a failed grasp, a dropped object)."""
        name = self.plan[self.step_index][0]
        self.step_index = self.plan.index((name, phase))
        self.phase_steps, self.anchor = 0, None

    def sub_goal(
        self, task: Any, name: str, phase: str, position: np.ndarray, info: dict[str, Any]
    ) -> tuple[np.ndarray, float, float, bool]:
        """The target, tolerance and gripper wish of one sub-goal, and whether it is reached."""
        from robosuite_tasks.pour import BOWL_HEIGHT

        index = ("eggs", "flour", "apple").index(name)
        held = task.held == index
        needs_hold = phase not in ("above", "descend", "close", "release", "withdraw")
        if needs_hold and not held and self.pinned is None:  # dropped (or never held): grasp it again
            self.back_to("above")
            phase = "above"

        def tolerated(angle: float) -> np.ndarray:
            """The current rotation (scaled), shortened to `angle` if it is larger."""
            rotation = position[3:]
            norm = float(np.linalg.norm(rotation))
            limit = TILT_SCALE * angle
            return rotation if norm <= limit else rotation * (limit / norm)

        grasp_rotation, carry_rotation = tolerated(COOK_GRASP_ROTATION), position[3:]
        grasp = task.grasp_point(index)

        def grip_goal(point: np.ndarray) -> np.ndarray:
            return np.append(point + self.offset, grasp_rotation)

        def object_goal(point: np.ndarray) -> np.ndarray:
            """The pour point's target that brings the held object's origin to `point` (an object not
            held, for a pinned goal: as if held by its grasp point with the hand at home rotation)."""
            origin = task.body_pose(task.graspable_body_ids[index])[0]
            carried = position[:3] - origin if held else grasp + self.offset - origin
            return np.append(point + carried, carry_rotation)

        def near(target: np.ndarray, tolerance: float) -> bool:
            return bool(np.linalg.norm(position - target) <= tolerance)

        open_, close = -1.0, 1.0
        bowl_above = task.bowl_position() + [0.0, 0.0, BOWL_HEIGHT + POUR_HEIGHT]
        if phase == "above":
            target = grip_goal(grasp + [0.0, 0.0, COOK_ABOVE])
            return target, POUR_TOLERANCE, open_, near(target, POUR_TOLERANCE)
        if phase == "descend":
            target = grip_goal(grasp)
            return target, COOK_GRASP_TOLERANCE, open_, near(target, COOK_GRASP_TOLERANCE)
        if phase == "close":
            if not held and self.phase_steps > COOK_REGRASP_S * self.steps_per_s:
                self.back_to("descend")
                return grip_goal(grasp), COOK_GRASP_TOLERANCE, open_, False
            return grip_goal(grasp), COOK_GRASP_TOLERANCE, close, held
        if phase in ("lift", "withdraw"):
            if self.anchor is None:
                self.anchor = position[:3] + [0.0, 0.0, COOK_LIFT if phase == "lift" else COOK_WITHDRAW]
            target = np.append(self.anchor, carry_rotation)
            gripper = close if phase == "lift" else open_
            return target, POUR_TOLERANCE, gripper, near(target, POUR_TOLERANCE)
        if phase == "carry":
            target = np.append(bowl_above, carry_rotation)
            return target, POUR_TOLERANCE, close, near(target, POUR_TOLERANCE)
        if phase == "pour":
            left = 1.0 - task.fractions(name)[0]
            wanted = task.flour_fraction if name == "flour" else (1.0 + task.eggs_min_poured) / 2
            target = np.append(bowl_above, TILT_SCALE * POUR_TILT * self.pour_axis)
            return target, POUR_TOLERANCE, close, left >= wanted
        if phase == "level":
            target = np.append(bowl_above, np.zeros(3))
            tolerance = TILT_SCALE * LEVEL_TILT
            return target, tolerance, close, near(target, tolerance)
        if phase == "release":
            if self.anchor is None:
                self.anchor = position[:3].copy()
            return np.append(self.anchor, carry_rotation), POUR_TOLERANCE, open_, not held
        points = {
            "above_bin": lambda: task.bin_position() + [0.0, 0.0, BIN_HEIGHT + 0.03],
            "into_bin": lambda: task.bin_position() + [0.0, 0.0, 0.025],
            "above_shelf": lambda: np.array([SHELF_CENTER[0], task.return_y, task.shelf_top + 0.04]),
            "onto_shelf": lambda: np.array([SHELF_CENTER[0], task.return_y, task.shelf_top + CUP_BOTTOM]),
            "above_bowl": lambda: (
                task.bowl_position() + [COOK_STIR_RADIUS, 0.0, BOWL_HEIGHT + APPLE_RADIUS + 0.03]
            ),
            "into_bowl": lambda: task.bowl_position() + [COOK_STIR_RADIUS, 0.0, 0.005 + APPLE_RADIUS + 0.008],
        }
        if phase in points:
            tolerance = COOK_GRASP_TOLERANCE if phase == "onto_shelf" else POUR_TOLERANCE
            target = object_goal(points[phase]())
            return target, tolerance, close, near(target, tolerance)
        if phase == "stir":
            relative = task.apple_position() - task.bowl_position()
            angle = float(np.arctan2(relative[1], relative[0])) + COOK_STIR_LEAD
            circle = task.bowl_position() + [
                COOK_STIR_RADIUS * np.cos(angle),
                COOK_STIR_RADIUS * np.sin(angle),
                0.005 + APPLE_RADIUS + 0.008,
            ]
            target = object_goal(circle)
            return target, POUR_TOLERANCE, close, task.stirred_passes >= task.stir_passes + 0.1
        raise ValueError(f"Unknown Cook sub-goal {phase!r} of {name!r}.")


#: Cook's sub-goals that are goals of goal-ward authority (`CookView.authority_goals`).
COOK_AUTHORITY_PHASES = ("above", "carry", "above_bin", "above_shelf", "above_bowl")
#: Cook's sub-goals per sub-task, in order (see `CookView`).
COOK_PHASES = {
    "eggs": ("above", "descend", "close", "lift", "carry", "pour", "level", "above_bin", "into_bin")
    + ("release", "withdraw"),
    "flour": ("above", "descend", "close", "lift", "carry", "pour", "level", "above_shelf", "onto_shelf")
    + ("release", "withdraw"),
    "apple": ("above", "descend", "close", "lift", "above_bowl", "into_bowl", "stir", "release", "withdraw"),
}


def cook_plan(task: Any) -> list[tuple[str, str]]:
    """The (sub-task, phase) sub-goals of the task's `subtask`, in order (`COOK_PHASES`)."""
    subtasks = SUBTASKS if task.subtask == "recipe" else (task.subtask,)
    return [(name, phase) for name in subtasks for phase in COOK_PHASES[name]]


def cook_pour_point_offset(task: Any) -> np.ndarray:
    """The pour point's offset from the grip site with the hand at home (world frame, m): where the egg
    container's lip is relative to its handle's grasp point, as it stands on the shelf (upright)."""
    return task.site_pose(task.lip_sites["eggs"])[0] - task.grasp_point(0)


class GraspView(TaskView):
    """The grip point, hand pitch and finger opening through the reach, approach, close and lift
    sub-goals of the intended style (module docstring)."""

    #: Whether the phase stays as set (a goal of `authority_goals`) instead of following the episode.
    pinned = False

    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        task = env.task_env
        self.style = float(np.asarray(info["goal"]).reshape(-1)[0])
        self.hold_steps = int(round(task.hold_time * task.control_freq))
        self.settle_steps = max(1, int(round(GRASP_SETTLE_S * task.control_freq)))
        self.phase, self.held, self.contact = "reach", 0, 0
        return np.asarray(info["goal"], dtype=np.float32)

    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        task = env.task_env
        position = self.position(env)
        opening = float(task.gripper_opening())
        grasp, style_pitch = task.grasp_target(self.style)
        approach_axis = np.array([0.0, np.cos(style_pitch), -np.sin(style_pitch)])
        pose = {"reach": grasp - GRASP_STANDOFF * approach_axis, "approach": grasp, "close": grasp}

        def distance(phase: str) -> float:
            return float(np.linalg.norm(position[:4] - np.append(pose[phase], TILT_SCALE * style_pitch)))

        if not self.pinned:
            # Consecutive steps with (positive) or without (negative) both fingers on the object.
            if bool(info["grasped"]):
                self.contact = max(self.contact, 0) + 1
            else:
                self.contact = min(self.contact, 0) - 1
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

    def position(self, env: gym.Env) -> np.ndarray:
        """The grip point, the hand's pitch (the approach axis below horizontal, scaled by `TILT_SCALE`)
        and the finger opening (scaled by `OPENING_SCALE`)."""
        task = env.task_env
        grip, rotation = task.site_pose(task.grip_site)
        pitch = float(np.arcsin(np.clip(-rotation[2, 2], -1.0, 1.0)))
        return np.concatenate([grip, [TILT_SCALE * pitch, OPENING_SCALE * float(task.gripper_opening())]])

    def end_effector(self, env: gym.Env) -> np.ndarray:
        task = env.task_env
        return task.site_pose(task.grip_site)[0]

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView]:
        """The reach (pre-grasp) sub-goal of each style the task asks for: its `style_levels`, or
        `count` evenly spaced styles over its `style_range` when its styles are uniform."""
        task, goals = env.task_env, {}
        for style in np.linspace(*task.style_range, task.style_levels or count):
            view = GraspView()
            view.reset(env, {**info, "goal": np.array([style], dtype=np.float32)}, rng)
            view.pinned = True
            goals[f"style {style:+.2g} reach"] = view
        return goals
