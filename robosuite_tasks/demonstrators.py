"""Scripted "kinesthetic" demonstrators of the robosuite tasks.

Each demonstrator plans a smooth, randomly varied motion of the held tool and tracks it with the MuJoCo
Jacobian (`PoseTracker`); the recorded action is the resulting arm joint-velocity command (rad/s) plus
the gripper button, which stays closed on the held tool.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_tasks.assistive_env import GRIPPER_CLOSED
from robosuite_tasks.control import PoseTracker, Reach, bent_reach
from robosuite_tasks.descriptions import TaskDemonstrator
from robosuite_tasks.feed import Feed
from robosuite_tasks.pour import BOWL_HEIGHT, Pour


class FeedDemonstrator(TaskDemonstrator):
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

    task_class = Feed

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

    def plan_episode(self, rng: np.random.Generator) -> None:
        self.tracker = PoseTracker(self.env.tip_site, self.env.home_qpos, self.env.max_joint_velocity)
        start, self.rotation = self.env.site_pose(self.env.tip_site)
        end = self.env.goal_point() + [*rng.uniform(-0.004, 0.004, size=2), rng.uniform(*self.hover_range)]
        self.reach = bent_reach(
            start, end, rng, self.duration_range, self.max_arc, self.lateral_spread, self.max_warp
        )
        self.t = 0.0

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        position = self.reach.position(self.t)
        velocity = (self.reach.position(self.t + self.dt) - position) / self.dt
        self.t += self.dt
        q_dot = self.tracker.joint_velocity(self.env, position, self.rotation, velocity)
        return np.append(q_dot, GRIPPER_CLOSED).astype(np.float32)


class PourDemonstrator(TaskDemonstrator):
    """Carries the cup level until its lip is above the bowl, tilts it about the lip, meters the outflow
    with closed-loop control of the tilt, pauses, tops up if needed, then straightens it and holds still.

    The carry is a randomly bent, warped minimum-jerk reach (see `FeedDemonstrator`) that brings the lip
    to a random pouring point above the bowl. The cup starts to tilt `overlap` seconds before the carry
    ends, briskly up to `approach_tilt`, then slowly. The demonstrator watches the balls, as a person
    watches a pour: it slows the tilting, holds it or eases it back when more balls leave than the
    episode's desired flow, or when the balls in the cup start to slide towards the lip (the frictionless
    pile tends to slide out as a block; holding at `slide_speed` meters it). Once the balls out of the
    cup, plus those about to leave (inside, but outside it `lookahead` seconds ahead at their velocity),
    reach the requested count, it *pauses*: turns the cup back by `pause_backoff` with the wrist, about
    the hand, so that the lip rises at once and the flow stops, and waits until the balls settle. If
    more than `top_up` balls are still missing it tilts again (briskly back to where the balls flowed,
    then slowly) to top up; otherwise, or when less than `final_time` of the episode is left, it
    straightens the cup. The speeds and the desired flow are drawn per episode.

    The defaults are tuned for Pour's cup (40 balls, ±4 allowed). For fewer balls and a tighter
    tolerance (Cook's flour, `FLOUR_METERING` in `robosuite_tasks/cook_demonstrator.py`): within
    `approach_balls` of the requested count it tilts on proportionally slower (down to `approach_floor`
    of its speed), so that the last balls leave one by one; and with `top_up_on_balls_out` a top-up
    pauses once at most `top_up` balls are missing out of the cup, counting only the balls more than
    `out_margin` out of it (the pause stops those about to leave, and one just over the lip falls back:
    counting them, a top-up of a few balls pauses before any leaves).

    The first look at the balls, when the tilting starts, measures their velocity over the whole carry
    (`watch_balls` is not called before), so most balls seem about to leave and the pour usually begins
    with a pause at tilt 0 (harmless: the cup waits until the balls seem still). With
    `top_up_on_balls_out` what follows counts as a top-up, so in practice the whole pour pauses on the
    balls past the lip (every traced flour pour did).

    Args:
        carry_range: Range of the carry duration, s.
        overlap: Time before the carry's end at which the tilting starts, s.
        pour_height_range: Range of the lip's height above the bowl's rim while pouring, m.
        tilt_speed_range: Range of the brisk tilting speed (up to `approach_tilt`, and back to the
            flowing tilt when topping up), rad/s.
        pour_speed_range: Range of the slow tilting speed, near and at the flowing tilt, rad/s.
        flow_range: Range of the desired outflow, balls/s.
        straighten_speed_range: Range of the speed of turning the cup back (pauses and straightening), rad/s.
        approach_tilt: Tilt after which the cup tilts slowly even before the first ball leaves, rad.
        max_tilt: Largest tilt, rad.
        flow_window: Control steps over which the outflow is measured.
        max_backoff: Fastest easing back, in units of the pouring speed.
        slide_speed: Median speed of the balls in the cup towards the lip at which the tilting holds, m/s.
        lookahead: Horizon of the prediction of the balls about to leave, s.
        pause_backoff: How far a pause turns the cup back, rad.
        top_up: Missing balls above which the demonstrator tilts again after a pause.
        approach_balls: Missing balls (counting those about to leave) below which the tilting on slows
            down in proportion; 0 never slows down.
        approach_floor: Smallest fraction of the tilting speed in the slow approach.
        out_margin: How far out of the cup a ball must be to count as out when a top-up pauses, m.
        top_up_on_balls_out: A top-up pauses on the balls `out_margin` out of the cup alone, once at most
            `top_up` are missing (otherwise on those out plus those about to leave, reaching the
            requested count).
        final_time: Time before the episode's end at which the cup is straightened whatever was poured, s.
        max_tilt_acceleration: Largest change of the tilt rate, rad/s², as a wrist cannot reverse at once.
    """

    task_class = Pour

    def __init__(
        self,
        carry_range: tuple[float, float] = (1.5, 2.0),
        overlap: float = 0.5,
        pour_height_range: tuple[float, float] = (0.03, 0.06),
        tilt_speed_range: tuple[float, float] = (0.5, 0.8),
        pour_speed_range: tuple[float, float] = (0.15, 0.2),
        flow_range: tuple[float, float] = (7.0, 11.0),
        straighten_speed_range: tuple[float, float] = (0.8, 1.2),
        approach_tilt: float = 0.76,
        max_tilt: float = 1.6,
        flow_window: int = 4,
        max_backoff: float = 1.0,
        slide_speed: float = 0.03,
        lookahead: float = 0.15,
        pause_backoff: float = 0.1,
        top_up: float = 2.0,
        approach_balls: float = 0.0,
        approach_floor: float = 0.25,
        out_margin: float = 0.0,
        top_up_on_balls_out: bool = False,
        final_time: float = 1.5,
        max_tilt_acceleration: float = 5.0,
    ):
        self.carry_range = carry_range
        self.overlap = overlap
        self.pour_height_range = pour_height_range
        self.tilt_speed_range = tilt_speed_range
        self.pour_speed_range = pour_speed_range
        self.flow_range = flow_range
        self.straighten_speed_range = straighten_speed_range
        self.approach_tilt = approach_tilt
        self.max_tilt = max_tilt
        self.flow_window = flow_window
        self.max_backoff = max_backoff
        self.slide_speed = slide_speed
        self.lookahead = lookahead
        self.pause_backoff = pause_backoff
        self.top_up = top_up
        self.approach_balls = approach_balls
        self.approach_floor = approach_floor
        self.out_margin = out_margin
        self.top_up_on_balls_out = top_up_on_balls_out
        self.final_time = final_time
        self.max_tilt_acceleration = max_tilt_acceleration

    def plan_episode(self, rng: np.random.Generator) -> None:
        self.plan(self.env, rng)

    def plan(self, scene: Any, rng: np.random.Generator) -> None:
        """Plan a pour from the scene's current state. `scene` is a `Pour` env, or anything with its
        attributes: `lip_site` (a site fixed to the hand, at the lip), `grip_site`, `home_qpos`,
        `max_joint_velocity`, `control_timestep`, `horizon` (steps left for the pour), `fraction`,
        `num_balls`, and `site_pose`, `cup_pose`, `bowl_position`, `ball_positions`, `cup_frame`,
        `inside_cup`, `arm_qpos`, `sim`, `arm_qvel_indexes` as in `Pour`."""
        self.env = scene
        self.tracker = PoseTracker(self.env.lip_site, self.env.home_qpos, self.env.max_joint_velocity)
        start, self.level = self.env.site_pose(self.env.lip_site)
        end = self.env.bowl_position() + [
            *rng.uniform(-0.015, 0.015, size=2),
            BOWL_HEIGHT + rng.uniform(*self.pour_height_range),
        ]
        via = (start + end) / 2 + [*rng.normal(0.0, 0.02, size=2), rng.uniform(0.0, 0.05)]
        self.carry = Reach(start, via, end, rng.uniform(*self.carry_range), rng.uniform(-0.3, 0.3))
        # The lip faces away from the hand: tilting it down turns the cup about the horizontal axis
        # perpendicular to that direction.
        forward = (start - self.env.cup_pose()[0])[:2]
        self.axis = np.cross([0.0, 0.0, 1.0], [*(forward / np.linalg.norm(forward)), 0.0])
        self.lip_from_hand = start - self.env.site_pose(self.env.grip_site)[0]
        self.tilt_speed = rng.uniform(*self.tilt_speed_range)
        self.pour_speed = rng.uniform(*self.pour_speed_range)
        self.dt = self.env.control_timestep
        self.flow = rng.uniform(*self.flow_range) * self.dt  # balls per control step
        self.straighten_speed = rng.uniform(*self.straighten_speed_range)
        self.target_out = self.env.fraction * self.env.num_balls
        self.end_time = self.env.horizon * self.dt - self.final_time
        self.phase, self.tilt, self.rate, self.flow_tilt, self.pause_tilt = "pour", 0.0, 0.0, 0.0, 0.0
        self.topping_up, self.balls_past_lip = False, 0  # tilting again after a pause
        self.lift = np.zeros(3)  # how far turning the cup back about the hand has raised the lip
        self.history: deque[int] = deque(maxlen=self.flow_window + 1)
        self.previous_balls = self.env.ball_positions()
        self.t = 0.0

    @property
    def finished(self) -> bool:
        """The pour is over: the cup is straight again after the last pour."""
        return self.phase == "straighten" and self.tilt <= 0.0 and self.rate == 0.0

    def watch_balls(self) -> tuple[int, int, float, float]:
        """Balls out of the cup, balls about to leave it, the outflow (balls per step), and how fast the
        balls in the cup slide towards the lip (m/s); with `top_up_on_balls_out`, also those more than
        `out_margin` out of it (`balls_past_lip`).

        A ball is about to leave when its position `lookahead` seconds ahead, at its current velocity,
        is outside the cup where the cup is now (world velocities: turning the cup moves no ball out).
        """
        balls = self.env.ball_positions()
        velocity, self.previous_balls = (balls - self.previous_balls) / self.dt, balls
        local, local_velocity = self.env.cup_frame(balls), velocity @ self.env.cup_pose()[1]
        in_cup = self.env.inside_cup(local)
        leaving = in_cup & ~self.env.inside_cup(local + self.lookahead * local_velocity)
        balls_out = self.env.num_balls - int(in_cup.sum())
        if self.top_up_on_balls_out:
            self.balls_past_lip = self.env.num_balls - int(self.env.inside_cup(local, self.out_margin).sum())
        self.history.append(balls_out)
        flow = (self.history[-1] - self.history[0]) / max(len(self.history) - 1, 1)
        slide = float(np.median(local_velocity[in_cup, 0])) if in_cup.any() else 0.0
        return balls_out, int(leaving.sum()), flow, slide

    def braked(self, speed: float, distance: float) -> float:
        """`speed`, slowed so that the tilt can stop within `distance` (rad) while its rate changes by at
        most `s = max_tilt_acceleration · dt` per step: stopping from `v` takes at most
        `(v²/2s + v/2 + s/8)·dt`; the last step covers what is left."""
        step = self.max_tilt_acceleration * self.dt
        distance = max(distance, 0.0)
        margin = max(distance - step * self.dt / 8, 0.0)
        stoppable = max(
            step * (np.sqrt(0.25 + 2 * margin / (step * self.dt)) - 0.5), min(step, distance / self.dt)
        )
        return min(speed, stoppable, distance / self.dt)

    def poured_enough(self, balls_out: int, leaving: int) -> bool:
        """Whether the pour (or top-up) pauses now."""
        if self.top_up_on_balls_out and self.topping_up:
            return self.balls_past_lip >= self.target_out - self.top_up
        return balls_out + leaving >= self.target_out

    def tilt_rate(self) -> float:
        """Tilt rate (rad/s) of the current phase, from what the demonstrator sees of the balls."""
        balls_out, leaving, flow, slide = self.watch_balls()
        if self.phase != "straighten" and self.t >= self.end_time:
            self.phase = "straighten"
        if self.phase == "pour" and self.poured_enough(balls_out, leaving):
            self.phase, self.flow_tilt = "pause", self.tilt
            self.pause_tilt = max(self.tilt - self.pause_backoff, 0.0)
        if self.phase == "pause" and self.tilt <= self.pause_tilt and leaving == 0 and flow == 0:
            self.phase = "pour" if balls_out < self.target_out - self.top_up else "straighten"
            self.topping_up = self.phase == "pour"
        if self.phase == "straighten":
            return -self.braked(self.straighten_speed, self.tilt)
        if self.phase == "pause":
            return -self.braked(self.straighten_speed, self.tilt - self.pause_tilt)
        slow = 1.0
        if self.approach_balls > 0:
            missing = self.target_out - balls_out - leaving
            slow = float(np.clip(missing / self.approach_balls, self.approach_floor, 1.0))
        if self.tilt < max(self.approach_tilt, self.flow_tilt - self.pause_backoff / 2):
            speed = self.tilt_speed
        else:
            # Tilt on below the desired flow and sliding speed, hold at them, ease back above them.
            excess = max(flow / self.flow if balls_out > 0 else 0.0, slide / self.slide_speed)
            speed = self.pour_speed * float(np.clip(1.0 - excess, -self.max_backoff, 1.0))
            if speed > 0:
                speed *= slow  # easing back is never slowed
        return min(speed, self.braked(self.tilt_speed, self.max_tilt - self.tilt))

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        rate = self.tilt_rate() if self.t >= self.carry.duration - self.overlap else 0.0
        change = self.max_tilt_acceleration * self.dt
        rate = self.rate = float(np.clip(rate, self.rate - change, self.rate + change))
        # Tilting on turns the cup about its lip; turning it back turns it with the wrist, about the
        # hand, as a person does, so that the lip rises at once and the flow stops.
        lip_velocity = np.zeros(3)
        if rate < 0:
            lip_from_hand = Rotation.from_rotvec(self.tilt * self.axis).apply(self.lip_from_hand)
            lip_velocity = np.cross(rate * self.axis, lip_from_hand)
        carry = self.carry.position(self.t)
        position = carry + self.lift
        velocity = (self.carry.position(self.t + self.dt) - carry) / self.dt + lip_velocity
        self.lift = self.lift + lip_velocity * self.dt
        self.tilt += rate * self.dt
        self.t += self.dt
        rotation = Rotation.from_rotvec(self.tilt * self.axis).as_matrix() @ self.level
        q_dot = self.tracker.joint_velocity(self.env, position, rotation, velocity, rate * self.axis)
        return np.append(q_dot, GRIPPER_CLOSED).astype(np.float32)
