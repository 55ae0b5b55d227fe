"""Task-space control through the MuJoCo Jacobian, and smooth human-like paths, for the demonstrators."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_tasks.assistive_env import AssistiveEnv


def minimum_jerk(tau: np.ndarray | float) -> np.ndarray:
    """The minimum-jerk time scaling `10τ³ - 15τ⁴ + 6τ⁵` of a point-to-point reach, τ clipped to [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


@dataclass(frozen=True)
class Reach:
    """A reach from `start` to `end` through a quadratic Bézier curve bent by `via`, in `duration` seconds.

    The progress along the curve follows a minimum-jerk profile in a warped time `τ + warp·sin(2πτ)/2π`
    (monotonic for |warp| < 1), so reaches differ in path *and* speed profile, as a person's do.
    """

    start: np.ndarray
    via: np.ndarray
    end: np.ndarray
    duration: float
    warp: float = 0.0

    def __post_init__(self):
        if not self.duration > 0:
            raise ValueError(f"Reach duration must be positive, got {self.duration}.")
        if not abs(self.warp) < 1:
            raise ValueError(f"Reach warp must be in (-1, 1), got {self.warp}.")

    def position(self, t: float) -> np.ndarray:
        """Point of the path at time `t` (s); stays at `end` after `duration`."""
        tau = np.clip(t / self.duration, 0.0, 1.0)
        s = minimum_jerk(tau + self.warp * np.sin(2 * np.pi * tau) / (2 * np.pi))
        return (1 - s) ** 2 * self.start + 2 * (1 - s) * s * self.via + s**2 * self.end


def bent_reach(
    start: np.ndarray,
    end: np.ndarray,
    rng: np.random.Generator,
    duration_range: tuple[float, float],
    max_arc: float,
    lateral_spread: float,
    max_warp: float,
) -> Reach:
    """A randomly varied `Reach` from `start` to `end`, as a person's reaches vary.

    The path bends through a via point up to `max_arc` (uniform) above the middle of the straight line
    and `lateral_spread` (standard deviation) to its side, horizontally; the duration is drawn from
    `duration_range` and the speed-profile warp from ±`max_warp`.
    """
    horizontal = (end - start)[:2]
    direction = horizontal / max(np.linalg.norm(horizontal), 1e-9)
    side = np.array([-direction[1], direction[0], 0.0])
    via = (start + end) / 2 + [0.0, 0.0, rng.uniform(0.0, max_arc)]
    via = via + side * rng.normal(0.0, lateral_spread)
    return Reach(start, via, end, rng.uniform(*duration_range), rng.uniform(-max_warp, max_warp))


def site_jacobian(env: AssistiveEnv, site: str) -> np.ndarray:
    """Jacobian (6 × 7) of a site's linear and angular velocity with respect to the arm joint velocities."""
    model, data = env.sim.model._model, env.sim.data._data
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, env.sim.model.site_name2id(site))
    return np.vstack([jacp, jacr])[:, env.arm_qvel_indexes]


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector that turns rotation matrix `current` into `target` (world frame)."""
    return Rotation.from_matrix(target @ current.T).as_rotvec()


@dataclass
class PoseTracker:
    """Joint velocities that make a site follow a pose reference, resolving redundancy towards a posture.

    `q̇ = J⁺_λ [v_ref + k_p e_p ; ω_ref + k_r e_R] + (I - J⁺_λ J) k_n (q_posture - q)`, with J⁺_λ the
    damped least-squares inverse; the result is scaled down uniformly to respect the joint-velocity limit.

    Args:
        site: Name of the tracked site.
        posture: Preferred arm configuration for the null space (rad).
        max_joint_velocity: Joint-velocity limit (rad/s).
        position_gain: Feedback gain on the position error, 1/s.
        rotation_gain: Feedback gain on the orientation error, 1/s.
        posture_gain: Null-space gain towards `posture`, 1/s.
        damping: Damping λ of the least-squares inverse.
    """

    site: str
    posture: np.ndarray
    max_joint_velocity: float
    position_gain: float = 5.0
    rotation_gain: float = 5.0
    posture_gain: float = 1.0
    damping: float = 0.02

    def joint_velocity(
        self,
        env: AssistiveEnv,
        position: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray | None = None,
        angular_velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """Arm joint velocities (rad/s) towards the reference pose (and along its velocity, if given)."""
        current_position, current_rotation = env.site_pose(self.site)
        twist = np.concatenate(
            [
                (np.zeros(3) if velocity is None else velocity)
                + self.position_gain * (position - current_position),
                (np.zeros(3) if angular_velocity is None else angular_velocity)
                + self.rotation_gain * rotation_error(rotation, current_rotation),
            ]
        )
        jac = site_jacobian(env, self.site)
        # One 6 × 6 solve gives both the damped inverse J⁺_λ and its null-space projector I - J⁺_λ J.
        inverse = jac.T @ np.linalg.inv(jac @ jac.T + self.damping**2 * np.eye(6))
        posture = self.posture_gain * (self.posture - env.arm_qpos())
        q_dot = inverse @ twist + posture - inverse @ (jac @ posture)
        return q_dot / max(1.0, np.max(np.abs(q_dot)) / self.max_joint_velocity)
