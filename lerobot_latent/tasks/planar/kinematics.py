"""Kinematics of planar serial arms with revolute joints and equal links (the paper's §V robots).

All functions broadcast over leading batch dimensions: `q` has shape `(..., n_joints)`.
"""

from __future__ import annotations

import numpy as np


def joint_positions(q: np.ndarray, link_length: float, base: np.ndarray | None = None) -> np.ndarray:
    """Positions of the base, every joint and the end effector: shape `(..., n_joints + 1, 2)`."""
    q = np.asarray(q, dtype=np.float64)
    angles = np.cumsum(q, axis=-1)
    steps = link_length * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    origin = np.zeros(2) if base is None else np.asarray(base, dtype=np.float64)
    zeros = np.zeros((*q.shape[:-1], 1, 2))
    return origin + np.concatenate([zeros, np.cumsum(steps, axis=-2)], axis=-2)


def end_effector(q: np.ndarray, link_length: float, base: np.ndarray | None = None) -> np.ndarray:
    """End-effector position, shape `(..., 2)`."""
    return joint_positions(q, link_length, base)[..., -1, :]


def end_effector_angle(q: np.ndarray) -> np.ndarray:
    """Orientation of the last link in the plane, shape `(...)`."""
    return np.sum(np.asarray(q, dtype=np.float64), axis=-1)


def jacobian(q: np.ndarray, link_length: float) -> np.ndarray:
    """Positional Jacobian d(end effector)/dq, shape `(..., 2, n_joints)`."""
    angles = np.cumsum(np.asarray(q, dtype=np.float64), axis=-1)
    dx = -link_length * np.sin(angles)
    dy = link_length * np.cos(angles)
    # Joint i moves every link from i outwards: reverse cumulative sums.
    jx = np.flip(np.cumsum(np.flip(dx, -1), -1), -1)
    jy = np.flip(np.cumsum(np.flip(dy, -1), -1), -1)
    return np.stack([jx, jy], axis=-2)


def damped_least_squares(jac: np.ndarray, task_velocity: np.ndarray, damping: float) -> np.ndarray:
    """Joint velocities `J^T (J J^T + λ² I)^-1 v`: a pseudo-inverse that stays bounded near singularities."""
    jjt = jac @ np.swapaxes(jac, -1, -2)
    eye = np.eye(jjt.shape[-1])
    return np.swapaxes(jac, -1, -2) @ np.linalg.solve(jjt + damping**2 * eye, task_velocity)


def redundancy_resolved_velocity(
    q: np.ndarray,
    task_velocity: np.ndarray,
    posture: np.ndarray,
    link_length: float,
    damping: float = 0.05,
    posture_gain: float = 1.0,
) -> np.ndarray:
    """Joint velocity that tracks `task_velocity` with the end effector and, in the null space, pulls
    the arm towards `posture`: the smooth redundancy resolution a human demonstrator would show."""
    jac = jacobian(q, link_length)
    primary = damped_least_squares(jac, task_velocity, damping)
    jac_pinv = np.linalg.pinv(jac)
    null_projector = np.eye(q.shape[-1]) - jac_pinv @ jac
    return primary + null_projector @ (posture_gain * (posture - q))


def inverse_kinematics(
    target: np.ndarray,
    q_init: np.ndarray,
    link_length: float,
    posture: np.ndarray | None = None,
    iterations: int = 200,
    tolerance: float = 1e-6,
) -> np.ndarray:
    """Joint positions that put the end effector on `target`, starting from (and staying near) `q_init`."""
    q = np.array(q_init, dtype=np.float64)
    posture = q.copy() if posture is None else np.asarray(posture, dtype=np.float64)
    for _ in range(iterations):
        error = np.asarray(target) - end_effector(q, link_length)
        if np.linalg.norm(error) < tolerance:
            break
        q = q + redundancy_resolved_velocity(q, error, posture, link_length, damping=0.01, posture_gain=0.1)
    return q
