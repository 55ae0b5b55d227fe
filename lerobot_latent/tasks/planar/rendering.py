"""Matplotlib drawing of planar arms, for `render()` frames and for figures."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import lerobot_latent.tasks.planar.kinematics as kinematics  # noqa: E402


def draw_arms(ax: plt.Axes, env, q: np.ndarray, color: str = "tab:blue", alpha: float = 1.0) -> None:
    """Draw every arm of `env` at joint configuration `q` on `ax`."""
    for arm_q, base in zip(env.arm_joints(q), env.bases, strict=True):
        points = kinematics.joint_positions(arm_q, env.link_length, base)
        ax.plot(points[:, 0], points[:, 1], "-o", color=color, alpha=alpha, lw=2, ms=3)


def render_arms(env, size_px: int = 320) -> np.ndarray:
    """An RGB frame (uint8, HWC) of the env's current state and, if it has one, its task geometry."""
    fig, ax = plt.subplots(figsize=(size_px / 80, size_px / 80), dpi=80)
    if hasattr(env, "draw_task"):
        env.draw_task(ax)
    draw_arms(ax, env, env.q)
    reach = env.link_length * env.n_joints
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach * 0.2, reach * 1.1)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame
