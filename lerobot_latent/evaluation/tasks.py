"""What each planar task contributes to the evaluation: its latent size, the task axis that consistency
is measured along, and the state error that controllability minimizes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from lerobot_latent.runtime.decoder import end_effector
from lerobot_latent.tasks.planar import kinematics
from lerobot_latent.tasks.planar.configs import (
    PlanarCircleEnvConfig,
    PlanarReachEnvConfig,
    PlanarRotateEnvConfig,
    PlanarSineEnvConfig,
    PlanarTaskConfig,
)
from lerobot_latent.tasks.planar.rotate import wrap_angle


def joint_error(env, q: Tensor, goal: Tensor) -> Tensor:
    """‖q − q_goal‖: the paper's state error."""
    return torch.linalg.norm(q - goal, dim=-1)


def end_effector_error(env, q: Tensor, goal: Tensor) -> Tensor:
    """Distance between all arms' end effectors and theirs at the goal (Rotate's measure)."""
    errors = []
    for i, base in enumerate(torch.as_tensor(env.bases, dtype=q.dtype)):
        joints = slice(i * env.n_joints, (i + 1) * env.n_joints)
        difference = end_effector(q[..., joints], env.link_length, base) - end_effector(
            goal[..., joints], env.link_length, base
        )
        errors.append(difference)
    return torch.linalg.norm(torch.cat(errors, dim=-1), dim=-1)


def sine_coordinate(env, q: np.ndarray) -> np.ndarray:
    """Position along the wave (the nearest wave parameter x of the end effector)."""
    return env.wave.nearest_x(kinematics.end_effector(q, env.link_length))


def sine_progress(env, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
    """End-effector distance moved, signed +1 when the end effector moves right (the paper's definition;
    for motion along the wave, right is the wave's direction of increasing x)."""
    moved = kinematics.end_effector(q_next, env.link_length) - kinematics.end_effector(q, env.link_length)
    return np.linalg.norm(moved, axis=-1) * np.sign(moved[..., 0])


def rotate_coordinate(env, q: np.ndarray) -> np.ndarray:
    """The box angle."""
    return env.box_pose(q)[1]


def rotate_progress(env, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
    """Change in orientation of the grippers (averaged over both arms), ignoring their location."""
    change = wrap_angle(env.gripper_poses(q_next)[..., 2] - env.gripper_poses(q)[..., 2])
    return change.mean(-1)


@dataclass(frozen=True)
class EvalTask:
    """A task as the evaluation sees it.

    Attributes:
        name: The `--env.type` name.
        latent_dim: Latent dimensions the models learn.
        env_config: Builds the task's EnvConfig.
        control_error: Final-state error minimized by the controllability search, `(env, q, goal)`.
        coordinate: Position along the task axis, to pick the consistency states (None: no R²).
        progress: Signed distance moved along the task axis by one transition (None: no R²).
        disentanglement: Whether to measure the angle between the latent axes' motions.
        reach: Whether to run the reach test.
    """

    name: str
    latent_dim: int
    env_config: Callable[[], PlanarTaskConfig]
    control_error: Callable[..., Tensor] = joint_error
    coordinate: Callable[..., np.ndarray] | None = None
    progress: Callable[..., np.ndarray] | None = None
    disentanglement: bool = False
    reach: bool = False


TASKS: dict[str, EvalTask] = {
    task.name: task
    for task in (
        EvalTask("planar_sine", 1, PlanarSineEnvConfig, coordinate=sine_coordinate, progress=sine_progress),
        EvalTask(
            "planar_rotate",
            1,
            PlanarRotateEnvConfig,
            control_error=end_effector_error,
            coordinate=rotate_coordinate,
            progress=rotate_progress,
        ),
        EvalTask("planar_circle", 2, PlanarCircleEnvConfig, disentanglement=True),
        EvalTask("planar_reach", 1, PlanarReachEnvConfig, reach=True),
    )
}
