"""Scripted "kinesthetic" demonstrations of the Cook recipe: reach, grasp, pour, recycle, return, stir.

A demonstration is a queue of segments, each planned from the scene's state when it starts: minimum-jerk
reaches of the grip site (bent through a random via point, random duration and speed warp, see `Reach`),
holds that press or release the gripper button, Pour's metered pouring (`PourDemonstrator`, through
`PourScene`), and a stir (the held apple circles the bowl's axis). The action is the tracker's arm
joint-velocity command plus the button (+1 closes, -1 opens).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from robosuite_tasks.control import PoseTracker, Reach, minimum_jerk
from robosuite_tasks.cook import APPLE_RADIUS, BIN_HEIGHT, SHELF_CENTER, SUBTASKS, Cook
from robosuite_tasks.demonstrators import PourDemonstrator
from robosuite_tasks.descriptions import TaskDemonstrator
from robosuite_tasks.grasping import GRIPPER_CLOSE, GRIPPER_OPEN
from robosuite_tasks.pour import BOWL_HEIGHT, CUP_BOTTOM, Pour

#: The flour's metering (`PourDemonstrator` arguments). Pour's defaults suit its 40-ball cup, ±4 balls;
#: the flour has 24 balls, ±2.4, and its last few balls, in a steep container, slide out as a block
#: (the pause came too late to stop it). So the tilting holds at a slower slide of the balls in the
#: container, the last 4 balls are approached slowly, and the pour tops up while more than 1 ball is
#: missing, pausing once the balls a ball diameter past the container leave at most 1 missing (as the
#: pour begins with a pause at tilt 0, see `PourDemonstrator`, this rule pauses the whole pour); the
#: balls about to leave are predicted 0.3 s ahead. The eggs (emptied whole) keep Pour's defaults.
FLOUR_METERING = {
    "slide_speed": 0.02,
    "lookahead": 0.3,
    "approach_balls": 4.0,
    "out_margin": 0.012,
    "top_up": 1.0,
    "top_up_on_balls_out": True,
}


class PourScene:
    """One Cook container as `PourDemonstrator` sees a Pour scene: its lip (a site fixed to the hand),
    its pose and balls, the requested fraction and the steps left for the pour. Everything else (the
    bowl, the arm, the simulation) is the Cook env's."""

    inside_cup = staticmethod(Pour.inside_cup)

    def __init__(self, env: Cook, name: str, fraction: float, steps: int):
        self._env = env
        self.name = name
        self.fraction = fraction
        self.num_balls = env.num_balls[name]
        self.horizon = steps
        self.lip_site = env.attach_hand_site(env.site_pose(env.lip_sites[name])[0])

    def __getattr__(self, attribute: str) -> Any:
        return getattr(self._env, attribute)

    def cup_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self._env.container_pose(self.name)

    def ball_positions(self) -> np.ndarray:
        return self._env.ball_positions(self.name)

    def cup_frame(self, points: np.ndarray) -> np.ndarray:
        return self._env.container_frame(self.name, points)


class Segment:
    """One piece of a demonstration: `start` plans it from the current state, `act` gives the action."""

    def start(self, demo: CookDemonstrator) -> None:
        self.demo, self.t = demo, 0.0

    def act(self) -> np.ndarray:
        raise NotImplementedError

    @property
    def done(self) -> bool:
        raise NotImplementedError


class Move(Segment):
    """A reach of the grip site to `target()` (evaluated at the start), the hand at its home rotation."""

    def __init__(self, target: Callable[[], np.ndarray], duration: float, gripper: float, arc: float = 0.0):
        self.target, self.duration, self.gripper, self.arc = target, duration, gripper, arc

    def start(self, demo: CookDemonstrator) -> None:
        super().start(demo)
        begin, end = demo.env.site_pose(demo.env.grip_site)[0], self.target()
        via = (begin + end) / 2 + [*demo.rng.normal(0.0, 0.01, size=2), self.arc]
        self.reach = Reach(begin, via, end, self.duration, demo.rng.uniform(-0.3, 0.3))

    def act(self) -> np.ndarray:
        dt = self.demo.dt
        position = self.reach.position(self.t)
        velocity = (self.reach.position(self.t + dt) - position) / dt
        self.t += dt
        return self.demo.track(position, velocity, self.gripper)

    @property
    def done(self) -> bool:
        return self.t >= self.duration


class Hold(Segment):
    """Hold the grip site where it is for `duration` seconds with the button at `gripper`."""

    def __init__(self, duration: float, gripper: float):
        self.duration, self.gripper = duration, gripper

    def start(self, demo: CookDemonstrator) -> None:
        super().start(demo)
        self.position = demo.env.site_pose(demo.env.grip_site)[0]

    def act(self) -> np.ndarray:
        self.t += self.demo.dt
        return self.demo.track(self.position, np.zeros(3), self.gripper)

    @property
    def done(self) -> bool:
        return self.t >= self.duration


class PourSegment(Segment):
    """Pour's metered pouring of the held container into the bowl (its carry, tilt and straightening),
    with `metering` overriding `PourDemonstrator`'s metering arguments."""

    def __init__(self, name: str, fraction: Callable[[], float], steps: int, metering: dict[str, float]):
        self.name, self.fraction, self.steps, self.metering = name, fraction, steps, metering

    def start(self, demo: CookDemonstrator) -> None:
        super().start(demo)
        self.step = 0
        self.pour = PourDemonstrator(**self.metering)
        self.pour.plan(PourScene(demo.env, self.name, self.fraction(), self.steps), demo.rng)

    def act(self) -> np.ndarray:
        self.step += 1
        return self.pour.act({})

    @property
    def done(self) -> bool:
        return self.pour.finished or self.step >= self.steps


class Stir(Segment):
    """Circle the held apple `passes` times about the bowl's axis (radius `radius`), minimum-jerk timed."""

    def __init__(self, radius: float, passes: float, duration: float):
        self.radius, self.passes, self.duration = radius, passes, duration

    def start(self, demo: CookDemonstrator) -> None:
        super().start(demo)
        env = demo.env
        self.offset = env.site_pose(env.grip_site)[0] - env.apple_position()
        self.center = env.apple_position() - [self.radius, 0.0, 0.0]
        self.direction = demo.rng.choice([-1.0, 1.0])

    def point(self, t: float) -> np.ndarray:
        angle = self.direction * 2 * np.pi * self.passes * minimum_jerk(t / self.duration)
        return self.center + self.offset + self.radius * np.array([np.cos(angle), np.sin(angle), 0.0])

    def act(self) -> np.ndarray:
        dt = self.demo.dt
        position = self.point(self.t)
        velocity = (self.point(self.t + dt) - position) / dt
        self.t += dt
        return self.demo.track(position, velocity, GRIPPER_CLOSE)

    @property
    def done(self) -> bool:
        return self.t >= self.duration


class CookDemonstrator(TaskDemonstrator):
    """Demonstrates the env's sub-task (or the whole recipe, the sub-tasks one after the other).

    - *eggs*: reach above the egg container's handle, descend, close, lift; pour all of it (Pour's
      demonstrator with fraction 1); carry it above the bin and let go; withdraw.
    - *flour*: the same grasp; pour the requested fraction; carry it to the requested place on the
      shelf, lower it onto the shelf, let go; withdraw.
    - *apple*: reach above the apple, descend, close, lift; carry it above the bowl and lower it in;
      stir (2.2–2.5 turns about the bowl's axis, 2–3 cm radius); let go; withdraw.

    Durations, via points, grasp offsets, stir radius and direction are drawn per episode, so the
    demonstrations vary continuously. After the last segment it holds still.

    Args:
        pour_steps: Longest pour of part of a container (carry, pour and straightening), control steps.
        empty_steps: Longest pour of a whole container (the eggs), control steps.
    """

    task_class = Cook

    def __init__(self, pour_steps: int = 180, empty_steps: int = 240):
        self.pour_steps = pour_steps
        self.empty_steps = empty_steps

    def plan_episode(self, rng: np.random.Generator) -> None:
        task_env, self.rng = self.env, rng
        self.tracker = PoseTracker(task_env.grip_site, task_env.home_qpos, task_env.max_joint_velocity)
        self.rotation = task_env.site_pose(task_env.grip_site)[1]
        self.home = task_env.site_pose(task_env.grip_site)[0]
        subtasks = SUBTASKS if task_env.subtask == "recipe" else (task_env.subtask,)
        self.segments: deque[Segment] = deque()
        for subtask in subtasks:
            self.segments.extend(getattr(self, f"plan_{subtask}")())
        self.segment: Segment = Hold(np.inf, GRIPPER_OPEN)
        self.next_segment()

    def next_segment(self) -> None:
        self.segment = self.segments.popleft() if self.segments else Hold(np.inf, GRIPPER_OPEN)
        self.segment.start(self)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        while self.segment.done:
            self.next_segment()
        return self.segment.act()

    def track(self, position: np.ndarray, velocity: np.ndarray, gripper: float) -> np.ndarray:
        """The action that moves the grip site along the reference, hand at its home rotation."""
        q_dot = self.tracker.joint_velocity(self.env, position, self.rotation, velocity)
        return np.append(q_dot, gripper).astype(np.float32)

    # --- plans ------------------------------------------------------------------------------------
    def grip_offset(self) -> np.ndarray:
        """Grip site minus the held object's origin (container bottom or apple center)."""
        env = self.env
        body = env.graspable_body_ids[env.held] if env.held >= 0 else env.eef_body_id
        return env.site_pose(env.grip_site)[0] - env.body_pose(body)[0]

    def grasp(self, index: int) -> list[Segment]:
        """Reach above graspable `index`, descend onto its grasp point, close, lift."""
        rng, env = self.rng, self.env

        def above() -> np.ndarray:
            return env.grasp_point(index) + [0.0, 0.0, rng.uniform(0.07, 0.09)]

        def at() -> np.ndarray:
            return env.grasp_point(index) + [*rng.uniform(-0.003, 0.003, size=2), rng.uniform(-0.004, 0.0)]

        def lifted() -> np.ndarray:
            return env.site_pose(env.grip_site)[0] + [0.0, 0.0, rng.uniform(0.08, 0.11)]

        return [
            Move(above, rng.uniform(1.4, 1.8), GRIPPER_OPEN, arc=rng.uniform(0.02, 0.05)),
            Move(at, rng.uniform(0.8, 1.0), GRIPPER_OPEN),
            Hold(rng.uniform(0.6, 0.7), GRIPPER_CLOSE),
            Move(lifted, rng.uniform(0.8, 1.0), GRIPPER_CLOSE),
        ]

    def pour(
        self, name: str, fraction: Callable[[], float], steps: int, metering: dict[str, float]
    ) -> list[Segment]:
        """Bring the held container to the home pose (where Pour's cup starts, and the arm's posture
        settles back to Pour's), then Pour's metered pouring with the `metering` arguments."""
        rng = self.rng

        def home() -> np.ndarray:
            return self.home + rng.normal(0.0, 0.01, size=3)

        return [
            Move(home, rng.uniform(1.5, 1.9), GRIPPER_CLOSE, arc=rng.uniform(0.0, 0.04)),
            Hold(rng.uniform(0.2, 0.4), GRIPPER_CLOSE),
            PourSegment(name, fraction, steps, metering),
        ]

    def withdraw(self) -> list[Segment]:
        """Let go, then move the hand up and back towards home."""
        rng, env = self.rng, self.env

        def up() -> np.ndarray:
            position = env.site_pose(env.grip_site)[0]
            return position + [0.0, 0.0, rng.uniform(0.12, 0.15)]  # clear of the handles on the shelf

        return [Hold(rng.uniform(0.4, 0.5), GRIPPER_OPEN), Move(up, rng.uniform(0.9, 1.1), GRIPPER_OPEN)]

    def plan_eggs(self) -> list[Segment]:
        rng, env = self.rng, self.env

        drop = np.array([*rng.uniform(-0.02, 0.02, size=2), rng.uniform(0.015, 0.03)])

        def above_bin() -> np.ndarray:
            return env.bin_position() + drop + [0.0, 0.0, BIN_HEIGHT] + self.grip_offset()

        def in_bin() -> np.ndarray:
            return env.bin_position() + drop + self.grip_offset()

        return [
            *self.grasp(0),
            *self.pour("eggs", lambda: 1.0, self.empty_steps, {}),
            Move(above_bin, rng.uniform(1.5, 2.0), GRIPPER_CLOSE, arc=rng.uniform(0.03, 0.06)),
            Move(in_bin, rng.uniform(0.8, 1.0), GRIPPER_CLOSE),
            *self.withdraw(),
        ]

    def plan_flour(self) -> list[Segment]:
        rng, env = self.rng, self.env
        place = np.array([SHELF_CENTER[0], env.return_y, env.shelf_top])
        place = place + [*rng.uniform(-0.008, 0.008, size=2), 0.0]

        def above_place() -> np.ndarray:
            return place + [0.0, 0.0, rng.uniform(0.03, 0.05)] + self.grip_offset()

        def on_shelf() -> np.ndarray:
            return place + [0.0, 0.0, CUP_BOTTOM] + self.grip_offset()

        return [
            *self.grasp(1),
            *self.pour("flour", lambda: env.flour_fraction, self.pour_steps, FLOUR_METERING),
            Move(above_place, rng.uniform(1.5, 2.0), GRIPPER_CLOSE, arc=rng.uniform(0.04, 0.07)),
            Move(on_shelf, rng.uniform(0.7, 0.9), GRIPPER_CLOSE),
            *self.withdraw(),
        ]

    def plan_apple(self) -> list[Segment]:
        rng, env = self.rng, self.env
        radius = rng.uniform(0.02, 0.03)
        low = 0.005 + APPLE_RADIUS + rng.uniform(0.006, 0.01)  # above the bowl's bottom

        def above_bowl() -> np.ndarray:
            return env.bowl_position() + [radius, 0.0, BOWL_HEIGHT + APPLE_RADIUS + 0.03] + self.grip_offset()

        def in_bowl() -> np.ndarray:
            return env.bowl_position() + [radius, 0.0, low] + self.grip_offset()

        return [
            *self.grasp(2),
            Move(above_bowl, rng.uniform(1.5, 2.0), GRIPPER_CLOSE, arc=rng.uniform(0.03, 0.06)),
            Move(in_bowl, rng.uniform(0.8, 1.0), GRIPPER_CLOSE),
            Stir(radius, rng.uniform(2.2, 2.5), rng.uniform(2.5, 3.5)),
            *self.withdraw(),
        ]
