"""Aligning the latent axes with the stick (the paper's Algorithm 1, line 3), by orthogonal Procrustes.

After training, each latent dimension moves the task in some direction that changes with the state. The
alignment estimates, over training states, the task-space motion of one step under each latent axis at
full deflection, `E(s)` (task dims × latent dims), and finds the rotation `R` that best maps the stick's
axes onto the task's designated directions `T` (e.g. Feed: right/left across the plate, up/down toward
and away from it): `R = argmin Σ_s ‖E(s) R − T‖²` over orthogonal `R`, solved by an SVD. `R` is stored
in the checkpoint (`latent_rotation`) and applied by `select_action` and `LatentController` alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.tasks.planar import kinematics

#: `task_position(env, q)`: the task-space point a person watches, for a batch of states `(B, n)`.
TaskPosition = Callable[[object, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class AlignmentTask:
    """What the alignment needs to know of a task.

    Attributes:
        position: The watched task-space point of a batch of states.
        directions: The designated task-space direction of each stick axis, shape `(k, d)` (a column per
            axis; need not be unit length), given the env.
    """

    position: TaskPosition
    directions: Callable[[object], np.ndarray]


def _planar_end_effector(env, q: np.ndarray) -> np.ndarray:
    return kinematics.end_effector(q, env.link_length)


def _rotate_angle(env, q: np.ndarray) -> np.ndarray:
    return env.box_pose(q)[1][:, None]


def _feed_tip(env, q: np.ndarray) -> np.ndarray:
    task_env = env.task_env
    return np.stack([task_env.site_position_at(state[:7], task_env.tip_site) for state in q])


def _feed_directions(env) -> np.ndarray:
    """Stick x: across the plate (world +y); stick y: from the fork's start toward the plate centre."""
    task_env = env.task_env
    toward = task_env.plate_center_top() - task_env.site_position_at(task_env.home_qpos, task_env.tip_site)
    return np.stack([[0.0, 1.0, 0.0], toward / np.linalg.norm(toward)], axis=1)


def _grip_site(env, q: np.ndarray) -> np.ndarray:
    task_env = env.task_env
    return np.stack([task_env.site_position_at(state[:7], task_env.grip_site) for state in q])


#: Tasks the alignment knows, by `--env.type`. Planar tasks: stick right moves the end effector right
#: (+x), and for 2-DoF latents stick up moves it up (+y); Rotate: stick right turns the box
#: counter-clockwise. Cook: stick x moves the gripper along the shelf (world +y), stick y away from the
#: person, toward the shelf (world +x).
ALIGNMENT_TASKS: dict[str, AlignmentTask] = {
    "planar_sine": AlignmentTask(_planar_end_effector, lambda env: np.array([[1.0], [0.0]])),
    "planar_reach": AlignmentTask(_planar_end_effector, lambda env: np.array([[1.0], [0.0]])),
    "planar_circle": AlignmentTask(_planar_end_effector, lambda env: np.eye(2)),
    "planar_rotate": AlignmentTask(_rotate_angle, lambda env: np.array([[1.0]])),
    "robosuite_feed": AlignmentTask(_feed_tip, _feed_directions),
    "robosuite_cook": AlignmentTask(_grip_site, lambda env: np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])),
}


def stick_effects(
    decoder: LatentDecoder, env, states: np.ndarray, position: TaskPosition, dt: float
) -> np.ndarray:
    """Task-space motion of one step under each stick axis at ±full deflection (central difference),
    shape `(B, k, d)`, with the decoder's current stick → latent map."""
    q = torch.as_tensor(states, dtype=torch.float32)
    effects = []
    for axis in range(decoder.latent_dim):
        unit = torch.zeros(len(states), decoder.latent_dim)
        unit[:, axis] = 1.0
        with torch.no_grad():
            forward = (q + decoder(unit, q) * dt).double().numpy()
            backward = (q + decoder(-unit, q) * dt).double().numpy()
        effects.append((position(env, forward) - position(env, backward)) / 2)
    return np.stack(effects, axis=-1)


def alignment_error_deg(effects: np.ndarray, directions: np.ndarray) -> float:
    """Mean angle (degrees) between each stick axis's motion and its designated direction."""
    dots = np.einsum("bkd,kd->bd", effects, directions)
    norms = np.linalg.norm(effects, axis=1) * np.linalg.norm(directions, axis=0)
    return float(np.degrees(np.arccos(np.clip(dots / np.maximum(norms, 1e-12), -1.0, 1.0))).mean())


def procrustes_rotation(effects: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The orthogonal `R` (d × d) minimizing `Σ_b ‖effects_b R − T‖²`, with `T` the unit directions."""
    unit = directions / np.linalg.norm(directions, axis=0, keepdims=True)
    u, _, v_t = np.linalg.svd(np.einsum("bkd,ke->de", effects, unit))
    return u @ v_t


@torch.no_grad()
def align(decoder: LatentDecoder, env, states: np.ndarray, task: AlignmentTask, dt: float) -> dict:
    """Set the decoder's model `latent_rotation` so the stick axes move along the task's directions.

    Returns `{"error_before_deg", "error_after_deg", "rotation"}` (errors over `states`).
    """
    model = decoder.model
    directions = task.directions(env)
    before = stick_effects(decoder, env, states, task.position, dt)
    error_before = alignment_error_deg(before, directions)
    current = model.latent_rotation.clone()
    model.latent_rotation.copy_(torch.eye(decoder.latent_dim))
    rotation = procrustes_rotation(stick_effects(decoder, env, states, task.position, dt), directions)
    model.latent_rotation.copy_(torch.as_tensor(rotation, dtype=current.dtype))
    after = stick_effects(decoder, env, states, task.position, dt)
    return {
        "error_before_deg": error_before,
        "error_after_deg": alignment_error_deg(after, directions),
        "rotation": rotation.tolist(),
    }
