"""Circle (paper §V-C): one 5-joint arm moves its end effector along, and between, concentric circles of
different radii, a 2-DoF latent task (tangential and radial motion)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import lerobot_latent.tasks.planar.kinematics as kinematics
from lerobot_latent.foundations.task_contract import EpisodeSpec
from lerobot_latent.tasks.planar.arm_env import PlanarArmEnv
from lerobot_latent.tasks.planar.demonstrator import PacedDemonstrator
from lerobot_latent.tasks.planar.sine import HOME_POSTURE


@dataclass(frozen=True)
class Annulus:
    """Concentric circles about `center` with radii in `[r_min, r_max]`, on the arc of polar angles
    `[angle_min, angle_max]` (radians, counterclockwise from +x)."""

    center: tuple[float, float] = (0.0, 2.5)
    r_min: float = 0.5
    r_max: float = 1.5
    angle_min: float = 0.1 * np.pi
    angle_max: float = 0.9 * np.pi

    def polar(self, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Radius and polar angle of each `position` (shape `(..., 2)`)."""
        offset = np.asarray(position, dtype=np.float64) - np.asarray(self.center)
        return np.linalg.norm(offset, axis=-1), np.arctan2(offset[..., 1], offset[..., 0])

    def point(self, radius: np.ndarray | float, angle: np.ndarray | float) -> np.ndarray:
        radius, angle = np.asarray(radius), np.asarray(angle)
        return np.asarray(self.center) + radius[..., None] * np.stack([np.cos(angle), np.sin(angle)], -1)

    def frame(self, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit tangential (counterclockwise) and radial (outwards) directions at `position`."""
        _, angle = self.polar(position)
        radial = np.stack([np.cos(angle), np.sin(angle)], -1)
        tangential = np.stack([-np.sin(angle), np.cos(angle)], -1)
        return tangential, radial

    def distance(self, position: np.ndarray) -> np.ndarray:
        """Distance from `position` to the annulus sector (0 inside)."""
        radius, angle = self.polar(position)
        radial_excess = np.maximum(0.0, np.maximum(self.r_min - radius, radius - self.r_max))
        angle_excess = np.maximum(0.0, np.maximum(self.angle_min - angle, angle - self.angle_max))
        return radial_excess + radius * angle_excess


class PlanarCircleEnv(PlanarArmEnv):
    """A 5-joint planar arm whose end effector moves within an annulus sector of concentric circles.

    Episodes start from varied redundant postures with the end effector at a random radius and angle.
    `task_error` is the end effector's distance to the annulus sector.

    Args:
        annulus: The circles.
        posture_spread: Standard deviation (rad) of the random joint offsets that seed each initial posture.
        **arm_kwargs: Forwarded to `PlanarArmEnv` (link length, dt, velocity limit, render mode).
    """

    def __init__(self, annulus: Annulus | None = None, posture_spread: float = 0.1, **arm_kwargs: Any):
        super().__init__(n_joints=5, n_arms=1, **arm_kwargs)
        self.annulus = annulus or Annulus()
        self.posture_spread = posture_spread

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """A random posture with its end effector at a random point of the annulus sector."""
        a = self.annulus
        while True:
            seed_posture = HOME_POSTURE + rng.normal(0.0, self.posture_spread, size=self.n_joints)
            margin = 0.1
            target = a.point(
                rng.uniform(a.r_min + margin, a.r_max - margin),
                rng.uniform(a.angle_min + margin, a.angle_max - margin),
            )
            q = kinematics.inverse_kinematics(target, seed_posture, self.link_length)
            if np.linalg.norm(kinematics.end_effector(q, self.link_length) - target) < 1e-4:
                return q

    def task_error(self, q: np.ndarray) -> float:
        return float(self.annulus.distance(kinematics.end_effector(q, self.link_length)))

    def draw_task(self, ax) -> None:
        a = self.annulus
        angles = np.linspace(a.angle_min, a.angle_max, 100)
        for radius in np.linspace(a.r_min, a.r_max, 3):
            curve = a.point(np.full_like(angles, radius), angles)
            ax.plot(curve[:, 0], curve[:, 1], color="0.7", lw=1)


class CircleDemonstrator(PacedDemonstrator):
    """Moves the end effector with a tangential and a radial speed: along circles, between them, or both.

    Each episode draws a direction in the (tangential, radial) plane uniformly and a speed; the speed
    oscillates slowly, and each component reverses at the annulus' borders. The end effector follows the
    exact polar step (so it stays on its circle when the radial speed is 0), redundancy resolved by damped
    least squares (the minimum-norm joint velocity).

    Args:
        speed_range: Range of the episode's mean end-effector speed (units/s).
        speed_variation: Relative amplitude of the slow speed oscillation within an episode.
    """

    goal_names = ("tangential_speed", "radial_speed")
    goal_units = ("length units/s", "length units/s")
    goal_description = (
        "the mean tangential (counterclockwise) and radial (outwards) end-effector speeds of the frame's "
        "motion; each changes sign at the annulus' borders"
    )

    env: PlanarCircleEnv

    def __init__(self, speed_range: tuple[float, float] = (0.2, 0.5), speed_variation: float = 0.25):
        super().__init__(speed_range, speed_variation)

    def plan_motion(self, rng: np.random.Generator) -> None:
        heading = rng.uniform(0, 2 * np.pi)
        self.components = np.array([np.cos(heading), np.sin(heading)])

    def step_spec(self) -> EpisodeSpec:
        """The current components: each reverses at the annulus' borders."""
        return EpisodeSpec(
            task="move the end effector along and between the circles",
            goal=(self.speed.mean * self.components).astype(np.float32),
        )

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        env, a = self.env, self.env.annulus
        q = observation["agent_pos"].astype(np.float64)
        end_effector = kinematics.end_effector(q, env.link_length)
        radius, angle = a.polar(end_effector)
        speed = self.speed.at(self.t)
        tangential, radial = speed * self.components * env.dt
        if not a.r_min <= radius + radial <= a.r_max:
            self.components[1] = -self.components[1]
            radial = -radial
        if not a.angle_min <= angle + tangential / radius <= a.angle_max:
            self.components[0] = -self.components[0]
            tangential = -tangential
        self.t += env.dt
        target = a.point(radius + radial, angle + tangential / radius)
        ee_velocity = (target - end_effector) / env.dt
        velocity = kinematics.damped_least_squares(kinematics.jacobian(q, env.link_length), ee_velocity, 0.05)
        return np.clip(velocity, -env.max_joint_velocity, env.max_joint_velocity).astype(np.float32)
