"""Sine (paper §V-A): one 5-joint arm moves its end effector along a sine wave, a 1-DoF latent task."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import lerobot_latent.tasks.planar.kinematics as kinematics
from lerobot_latent.foundations.task_contract import EpisodeSpec
from lerobot_latent.tasks.planar.arm_env import PlanarArmEnv
from lerobot_latent.tasks.planar.demonstrator import PacedDemonstrator


@dataclass(frozen=True)
class SineWave:
    """The curve `y = offset + amplitude·sin(2π x / wavelength)` for `x_min ≤ x ≤ x_max`."""

    amplitude: float = 0.5
    wavelength: float = 3.0
    offset: float = 3.0
    x_min: float = -1.0
    x_max: float = 1.0

    def point(self, x: np.ndarray | float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = self.offset + self.amplitude * np.sin(2 * np.pi * x / self.wavelength)
        return np.stack([x, y], axis=-1)

    def slope(self, x: np.ndarray | float) -> np.ndarray:
        k = 2 * np.pi / self.wavelength
        return self.amplitude * k * np.cos(k * np.asarray(x, dtype=np.float64))

    def unit_tangent(self, x: np.ndarray | float) -> np.ndarray:
        """Direction of increasing x along the wave, shape `(..., 2)`."""
        slope = self.slope(x)
        tangent = np.stack([np.ones_like(slope), slope], axis=-1)
        return tangent / np.linalg.norm(tangent, axis=-1, keepdims=True)

    def nearest_x(self, position: np.ndarray, resolution: int = 601, newton_steps: int = 3) -> np.ndarray:
        """Parameter of the wave point nearest to each `position` (shape `(..., 2)`).

        A grid search brackets the nearest point; Newton steps on d/dx ‖p(x) − position‖² refine it.
        """
        position = np.asarray(position, dtype=np.float64)
        grid = np.linspace(self.x_min, self.x_max, resolution)
        distances = np.linalg.norm(position[..., None, :] - self.point(grid), axis=-1)
        x = grid[np.argmin(distances, axis=-1)]
        k = 2 * np.pi / self.wavelength
        for _ in range(newton_steps):
            dy = position[..., 1] - self.point(x)[..., 1]
            slope = self.slope(x)
            curvature = -self.amplitude * k**2 * np.sin(k * x)
            gradient = (x - position[..., 0]) - dy * slope
            hessian = 1 + slope**2 - dy * curvature
            x = np.clip(x - gradient / hessian, self.x_min, self.x_max)
        return x

    def distance(self, position: np.ndarray) -> np.ndarray:
        """Distance from each `position` to the wave."""
        return np.linalg.norm(np.asarray(position) - self.point(self.nearest_x(position)), axis=-1)


#: An elbow-up posture that seeds the random initial postures (which are then projected onto the wave).
HOME_POSTURE = np.array([1.2, 0.5, -0.3, -0.4, -0.6])


class PlanarSineEnv(PlanarArmEnv):
    """A 5-joint planar arm whose end effector should move along a sine wave.

    Episodes start from varied redundant postures whose end effector already lies on the wave, so the
    joint configuration is not a function of the position along the wave alone.

    Args:
        amplitude: Amplitude of the wave.
        wavelength: Wavelength of the wave.
        half_width: The wave spans `-half_width ≤ x ≤ half_width`.
        posture_spread: Standard deviation (rad) of the random joint offsets from `HOME_POSTURE` that seed
            each initial posture before it is projected onto the wave.
        **arm_kwargs: Forwarded to `PlanarArmEnv` (link length, dt, velocity limit, render mode).
    """

    def __init__(
        self,
        amplitude: float = 0.5,
        wavelength: float = 3.0,
        half_width: float = 1.0,
        posture_spread: float = 0.1,
        **arm_kwargs: Any,
    ):
        super().__init__(n_joints=5, n_arms=1, **arm_kwargs)
        self.wave = SineWave(amplitude=amplitude, wavelength=wavelength, x_min=-half_width, x_max=half_width)
        self.posture_spread = posture_spread

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """A random posture with its end effector on a random point of the wave."""
        while True:
            seed_posture = HOME_POSTURE + rng.normal(0.0, self.posture_spread, size=self.n_joints)
            target = self.wave.point(rng.uniform(self.wave.x_min + 0.2, self.wave.x_max - 0.2))
            q = kinematics.inverse_kinematics(target, seed_posture, self.link_length)
            if np.linalg.norm(kinematics.end_effector(q, self.link_length) - target) < 1e-4:
                return q

    def task_error(self, q: np.ndarray) -> float:
        return float(self.wave.distance(kinematics.end_effector(q, self.link_length)))

    def draw_task(self, ax) -> None:
        curve = self.wave.point(np.linspace(self.wave.x_min, self.wave.x_max, 200))
        ax.plot(curve[:, 0], curve[:, 1], color="0.6", lw=1.5)


class SineDemonstrator(PacedDemonstrator):
    """Moves the end effector along the wave at a smoothly varying speed, reversing at the wave's ends.

    Redundancy is resolved smoothly by damped least squares on the Jacobian (the minimum-norm joint
    velocity), so each demonstration keeps the joint coordination of its own initial posture.

    Args:
        speed_range: Range of the episode's mean speed along the wave (units/s).
        speed_variation: Relative amplitude of the slow speed oscillation within an episode.
    """

    goal_names = ("direction", "speed")
    goal_units = ("1", "length units/s")
    goal_description = (
        "the direction along the wave (+1: towards +x) of the frame's action, and the episode's mean speed"
    )

    env: PlanarSineEnv

    def __init__(self, speed_range: tuple[float, float] = (0.2, 0.6), speed_variation: float = 0.25):
        super().__init__(speed_range, speed_variation)

    def plan_motion(self, rng: np.random.Generator) -> None:
        self.direction = float(rng.choice([-1.0, 1.0]))

    def step_spec(self) -> EpisodeSpec:
        """The current direction: it reverses at the wave's ends, so each segment is labelled by its own."""
        side = "right" if self.direction > 0 else "left"
        return EpisodeSpec(
            task=f"move the end effector {side} along the sine wave",
            goal=np.array([self.direction, self.speed.mean], dtype=np.float32),
        )

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        env, wave = self.env, self.env.wave
        q = observation["agent_pos"].astype(np.float64)
        end_effector = kinematics.end_effector(q, env.link_length)
        x = float(wave.nearest_x(end_effector))
        speed = self.speed.at(self.t)
        dx = speed * env.dt / np.sqrt(1 + wave.slope(x) ** 2)
        if not wave.x_min <= x + self.direction * dx <= wave.x_max:
            self.direction = -self.direction
        self.t += env.dt
        ee_velocity = (wave.point(x + self.direction * dx) - end_effector) / env.dt
        velocity = kinematics.damped_least_squares(kinematics.jacobian(q, env.link_length), ee_velocity, 0.05)
        return np.clip(velocity, -env.max_joint_velocity, env.max_joint_velocity).astype(np.float32)
