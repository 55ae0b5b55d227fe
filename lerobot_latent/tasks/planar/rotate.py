"""Rotate (paper §V-B): two 5-joint arms hold a box and rotate it about a fixed point, a 1-DoF latent task.

The grip is a closed chain: each gripper's position and orientation are fixed in the box frame, so the
box pose (and with it the pivot) is a function of the joint state. The pivot is a fixed offset in the box
frame; since every episode starts from a different box pose, every state has a different pivot in the
world, yet a conditional decoder can recover it from the state alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import lerobot_latent.tasks.planar.kinematics as kinematics
from lerobot_latent.foundations.task_contract import EpisodeSpec
from lerobot_latent.tasks.planar.arm_env import PlanarArmEnv
from lerobot_latent.tasks.planar.demonstrator import PacedDemonstrator


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to `[-π, π)`."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def rotation(angle: np.ndarray | float) -> np.ndarray:
    """2-D rotation matrices, shape `(..., 2, 2)`."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def end_effector_pose(q: np.ndarray, link_length: float, base: np.ndarray) -> np.ndarray:
    """`(x, y, orientation)` of the end effector, shape `(..., 3)`."""
    position = kinematics.end_effector(q, link_length, base)
    return np.concatenate([position, kinematics.end_effector_angle(q)[..., None]], axis=-1)


def pose_jacobian(q: np.ndarray, link_length: float) -> np.ndarray:
    """d(x, y, orientation)/dq, shape `(..., 3, n_joints)`: the positional Jacobian plus a row of ones."""
    positional = kinematics.jacobian(q, link_length)
    ones = np.ones((*positional.shape[:-2], 1, positional.shape[-1]))
    return np.concatenate([positional, ones], axis=-2)


def pose_inverse_kinematics(
    target: np.ndarray, q_init: np.ndarray, link_length: float, base: np.ndarray, iterations: int = 300
) -> np.ndarray:
    """Joint positions whose end-effector pose is `target` (x, y, orientation), starting from `q_init`."""
    q = np.array(q_init, dtype=np.float64)
    for _ in range(iterations):
        error = np.asarray(target) - end_effector_pose(q, link_length, base)
        error[2] = wrap_angle(error[2])
        if np.linalg.norm(error) < 1e-8:
            break
        q = q + kinematics.damped_least_squares(pose_jacobian(q, link_length), error, 0.01)
    return q


@dataclass(frozen=True)
class BoxGrip:
    """The box and how the two grippers hold it, all in the box frame.

    Attributes:
        width: Distance between the two grip points (the box's width).
        height: Box height (drawing only).
        pivot: The fixed point the box rotates about, in the box frame.
        grip_angles: Orientation of each gripper relative to the box (left grips pointing right, right
            pointing left).
    """

    width: float = 1.0
    height: float = 0.4
    pivot: tuple[float, float] = (0.0, -0.6)
    grip_angles: tuple[float, float] = (0.0, np.pi)

    @property
    def grip_points(self) -> np.ndarray:
        """Grip positions in the box frame, shape `(2, 2)`."""
        return np.array([[-self.width / 2, 0.0], [self.width / 2, 0.0]])

    def gripper_poses(self, center: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
        """Pose `(x, y, orientation)` of both grippers for a box pose, shape `(..., 2, 3)`."""
        center, angle = np.asarray(center, dtype=np.float64), np.asarray(angle, dtype=np.float64)
        points = center[..., None, :] + np.einsum("...ij,gj->...gi", rotation(angle), self.grip_points)
        angles = angle[..., None] + np.asarray(self.grip_angles)
        return np.concatenate([points, angles[..., None]], axis=-1)

    def box_pose(self, gripper_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Box center `(..., 2)` and angle `(...)` implied by the grippers (averaged over both arms)."""
        implied = gripper_poses[..., 2] - np.asarray(self.grip_angles)
        angle = np.arctan2(np.sin(implied).mean(-1), np.cos(implied).mean(-1))
        offsets = np.einsum("...ij,gj->...gi", rotation(angle), self.grip_points)
        return (gripper_poses[..., :2] - offsets).mean(-2), angle

    def pivot_point(self, center: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """The pivot in the world frame, shape `(..., 2)`."""
        return np.asarray(center) + rotation(angle) @ np.asarray(self.pivot)


#: A posture of the left arm that holds the box near the middle of the workspace.
LEFT_HOME_POSTURE = np.array([1.3, 0.2, -0.4, -0.5, -0.6])


def mirrored(q: np.ndarray) -> np.ndarray:
    """The right arm's posture mirroring the left arm's `q` about the vertical axis."""
    return np.concatenate([[np.pi - q[0]], -np.asarray(q[1:])])


class PlanarRotateEnv(PlanarArmEnv):
    """Two 5-joint planar arms (bases at `(∓base_separation/2, 0)`) that hold a box.

    The state is both arms' joints (10), the action their joint velocities. `task_error` is the violation
    of the closed-chain grip: how far the right gripper's pose, seen from the left gripper, is from the
    grip's nominal relative pose (position error plus orientation error).

    Args:
        grip: Box geometry, grip and pivot.
        base_separation: Distance between the two arm bases.
        box_angle_range: Initial box angles are drawn from `±box_angle_range`.
        posture_spread: Standard deviation (rad) of the random offsets from the home postures that seed
            each arm's inverse kinematics (0: the postures follow from the box pose alone).
        **arm_kwargs: Forwarded to `PlanarArmEnv` (link length, dt, velocity limit, render mode).
    """

    def __init__(
        self,
        grip: BoxGrip | None = None,
        base_separation: float = 4.0,
        box_angle_range: float = 0.4,
        posture_spread: float = 0.0,
        **arm_kwargs: Any,
    ):
        half = base_separation / 2
        super().__init__(n_joints=5, n_arms=2, bases=np.array([[-half, 0.0], [half, 0.0]]), **arm_kwargs)
        self.grip = grip or BoxGrip()
        self.box_angle_range = box_angle_range
        self.posture_spread = posture_spread

    def gripper_poses(self, q: np.ndarray | None = None) -> np.ndarray:
        """Pose `(x, y, orientation)` of both grippers, shape `(..., 2, 3)`."""
        joints = self.arm_joints(q)
        return np.stack(
            [end_effector_pose(joints[..., i, :], self.link_length, self.bases[i]) for i in range(2)], -2
        )

    def box_pose(self, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Box center and angle held at joint state `q`."""
        return self.grip.box_pose(self.gripper_poses(q))

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """Both arms gripping a box at a random pose, each arm in a random redundant posture."""
        while True:
            center = np.array([rng.uniform(-0.4, 0.4), rng.uniform(2.0, 2.6)])
            angle = rng.uniform(-self.box_angle_range, self.box_angle_range)
            targets = self.grip.gripper_poses(center, angle)
            homes = (LEFT_HOME_POSTURE, mirrored(LEFT_HOME_POSTURE))
            q = np.concatenate(
                [
                    pose_inverse_kinematics(
                        targets[i],
                        homes[i] + rng.normal(0.0, self.posture_spread, self.n_joints),
                        self.link_length,
                        self.bases[i],
                    )
                    for i in range(2)
                ]
            )
            if self.task_error(q) < 1e-6:
                return q

    def task_error(self, q: np.ndarray) -> float:
        poses = self.gripper_poses(q)
        relative = rotation(-poses[0, 2]) @ (poses[1, :2] - poses[0, :2])
        nominal = self.grip.gripper_poses(np.zeros(2), 0.0)
        position_error = np.linalg.norm(relative - (nominal[1, :2] - nominal[0, :2]))
        angle_error = abs(wrap_angle(poses[1, 2] - poses[0, 2] - (nominal[1, 2] - nominal[0, 2])))
        return float(position_error + angle_error)

    def draw_task(self, ax, q: np.ndarray | None = None, color: str = "lightblue") -> None:
        """The box (at `q`, default the current state) and its pivot."""
        center, angle = self.box_pose(q)
        w, h = self.grip.width / 2, self.grip.height / 2
        corners = center + np.array([[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]]) @ rotation(angle).T
        ax.fill(corners[:, 0], corners[:, 1], color=color, alpha=0.5, zorder=0)
        pivot = self.grip.pivot_point(center, angle)
        ax.plot(*pivot, "o", color="teal", ms=6)


class RotateDemonstrator(PacedDemonstrator):
    """Rotates the box about its pivot at a smoothly varying angular speed, keeping the grip closed.

    At every step the box pose is read from the state, rotated by `ω·dt` about its pivot, and each gripper
    is sent towards its grip pose on the rotated box through its own 3-row (position and orientation)
    Jacobian with damped least squares (the minimum-norm joint velocity). The action is therefore a
    function of the state and the scalar ω, and grip errors are corrected rather than accumulated.

    Args:
        speed_range: Range of the episode's mean angular speed (rad/s).
        speed_variation: Relative amplitude of the slow speed oscillation within an episode.
        angle_limit: The rotation reverses when the box angle would leave `±angle_limit`.
    """

    goal_names = ("direction", "angular_speed")
    goal_units = ("1", "rad/s")
    goal_description = (
        "the sense of rotation (+1: counterclockwise) of the frame's action, and the episode's mean "
        "angular speed"
    )

    def __init__(
        self,
        speed_range: tuple[float, float] = (0.1, 0.3),
        speed_variation: float = 0.25,
        angle_limit: float = 0.7,
    ):
        super().__init__(speed_range, speed_variation)
        self.angle_limit = angle_limit

    def plan_motion(self, rng: np.random.Generator) -> None:
        self.direction = float(rng.choice([-1.0, 1.0]))

    def step_spec(self) -> EpisodeSpec:
        """The current sense of rotation: it reverses at the angle limits."""
        sense = "counterclockwise" if self.direction > 0 else "clockwise"
        return EpisodeSpec(
            task=f"rotate the box {sense} about its pivot",
            goal=np.array([self.direction, self.speed.mean], dtype=np.float32),
        )

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        env = self.env
        q = observation["agent_pos"].astype(np.float64)
        _, angle = env.box_pose(q)
        speed = self.speed.at(self.t)
        if abs(angle + self.direction * speed * env.dt) > self.angle_limit:
            self.direction = -self.direction
        self.t += env.dt
        return rotate_action(env, q, self.direction * speed)


def rotate_action(env: PlanarRotateEnv, q: np.ndarray, angular_velocity: float) -> np.ndarray:
    """Joint velocities that rotate the held box about its pivot at `angular_velocity` (rad/s)."""
    center, angle = env.box_pose(q)
    pivot = env.grip.pivot_point(center, angle)
    step = angular_velocity * env.dt
    next_center = pivot + rotation(step) @ (center - pivot)
    targets = env.grip.gripper_poses(next_center, angle + step)
    twist = (targets - env.gripper_poses(q)) / env.dt
    twist[:, 2] = wrap_angle(twist[:, 2] * env.dt) / env.dt
    joints = env.arm_joints(q)
    velocity = np.concatenate(
        [
            kinematics.damped_least_squares(pose_jacobian(joints[i], env.link_length), twist[i], 0.05)
            for i in range(2)
        ]
    )
    return np.clip(velocity, -env.max_joint_velocity, env.max_joint_velocity).astype(np.float32)
