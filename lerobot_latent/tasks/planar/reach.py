"""Reach (paper §V-D): one 5-joint arm reaches from a start location to a goal region, a 1-DoF latent
task in which z chooses where in the region the end effector arrives."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import lerobot_latent.tasks.planar.kinematics as kinematics
from lerobot_latent.foundations.task_contract import EpisodeSpec
from lerobot_latent.tasks.planar.arm_env import PlanarArmEnv
from lerobot_latent.tasks.planar.demonstrator import PlanarDemonstrator

#: The start posture: elbow up and to the left, end effector at about (0.0, 1.8).
START_POSTURE = np.array([2.67, -0.37, -0.73, -1.17, -1.29])


@dataclass(frozen=True)
class GoalRegion:
    """The axis-aligned rectangle `[x_min, x_max] × [y_min, y_max]` of goals."""

    x_min: float = -1.5
    x_max: float = 1.5
    y_min: float = 3.4
    y_max: float = 3.8

    def sample(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Goals drawn uniformly from the region, shape `(2,)` or `(size, 2)`."""
        shape = () if size is None else (size,)
        return np.stack(
            [rng.uniform(self.x_min, self.x_max, shape), rng.uniform(self.y_min, self.y_max, shape)], -1
        )

    def distance(self, position: np.ndarray) -> np.ndarray:
        """Distance from `position` to the region (0 inside)."""
        position = np.asarray(position, dtype=np.float64)
        low, high = np.array([self.x_min, self.y_min]), np.array([self.x_max, self.y_max])
        return np.linalg.norm(position - np.clip(position, low, high), axis=-1)


class PlanarReachEnv(PlanarArmEnv):
    """A 5-joint planar arm that starts near `START_POSTURE` and should end in the goal region.

    `task_error` is the end effector's distance to the goal region.

    Args:
        region: The goal region.
        posture_spread: Standard deviation (rad) of the random joint offsets of the initial posture.
        **arm_kwargs: Forwarded to `PlanarArmEnv` (link length, dt, velocity limit, render mode).
    """

    def __init__(self, region: GoalRegion | None = None, posture_spread: float = 0.05, **arm_kwargs: Any):
        super().__init__(n_joints=5, n_arms=1, **arm_kwargs)
        self.region = region or GoalRegion()
        self.posture_spread = posture_spread

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        return START_POSTURE + rng.normal(0.0, self.posture_spread, size=self.n_joints)

    def task_error(self, q: np.ndarray) -> float:
        return float(self.region.distance(kinematics.end_effector(q, self.link_length)))

    def draw_task(self, ax) -> None:
        r = self.region
        ax.fill(
            [r.x_min, r.x_max, r.x_max, r.x_min],
            [r.y_min, r.y_min, r.y_max, r.y_max],
            color="gold",
            alpha=0.3,
        )


class ReachDemonstrator(PlanarDemonstrator):
    """Moves the end effector in a straight line towards a goal drawn from the region, slowing on arrival.

    The end-effector speed is `speed` until `slow_radius` from the goal, then proportional to the
    remaining distance; redundancy is resolved by damped least squares (the minimum-norm joint velocity).

    Args:
        speed: Cruise speed of the end effector (units/s).
        slow_radius: Distance from the goal below which the end effector slows down.
    """

    goal_names = ("goal_x", "goal_y")
    goal_units = ("length units", "length units")
    goal_description = "the goal position of the end effector (arm base at the origin)"

    def __init__(self, speed: float = 0.6, slow_radius: float = 0.3):
        self.speed = speed
        self.slow_radius = slow_radius

    env: PlanarReachEnv

    def plan_episode(self, rng: np.random.Generator) -> None:
        self.goal = self.env.region.sample(rng)

    def step_spec(self) -> EpisodeSpec:
        """The episode's goal (the same at every step)."""
        return EpisodeSpec(
            task=f"reach the goal at ({self.goal[0]:.2f}, {self.goal[1]:.2f})",
            goal=self.goal.astype(np.float32),
        )

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        env = self.env
        q = observation["agent_pos"].astype(np.float64)
        offset = self.goal - kinematics.end_effector(q, env.link_length)
        distance = float(np.linalg.norm(offset))
        ee_velocity = offset / max(distance, 1e-9) * self.speed * min(1.0, distance / self.slow_radius)
        velocity = kinematics.damped_least_squares(kinematics.jacobian(q, env.link_length), ee_velocity, 0.05)
        return np.clip(velocity, -env.max_joint_velocity, env.max_joint_velocity).astype(np.float32)
