"""Joystick-readiness of a latent action (paper §III: controllable, consistent, *scalable*): zero input
stops the arm, full deflection covers the demonstrations, and the motion is proportional in between.

"Zero input stops" is measured against the demonstrations' *moving* frames as well as all of them:
demonstrations that hold still (Feed waits above the morsel after its reach) make the median
demonstrated action tiny, and a ratio to it large however still the arm is. `zero_input_speeds` states
the same in task terms: the joint speed (rad/s) and the tool speed (m/s: the hand or the tool tip,
whichever is faster) at z = 0, against the demonstrations' moving speeds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from lerobot_latent.policies.latent_action import LatentActionPolicy
from lerobot_latent.runtime.decoder import LatentDecoder

#: A demonstrated frame *moves* if its action is farther from the stop command than this fraction of the
#: farthest demonstrated action (the fastest demonstrated motion, which full deflection reaches).
MOVING_FRACTION = 0.05


def moving_frames(
    demonstrated_actions: np.ndarray, stop: np.ndarray, fraction: float = MOVING_FRACTION
) -> np.ndarray:
    """Boolean mask of the demonstrated frames that move: `‖a − stop‖ > fraction · max ‖a − stop‖`."""
    distance = np.linalg.norm(demonstrated_actions - stop, axis=-1)
    return distance > fraction * distance.max()


def zero_actions(decoder: LatentDecoder, states: np.ndarray) -> np.ndarray:
    """φ(0, s) at each of `states`, float64."""
    with torch.no_grad():
        latent = torch.zeros(len(states), decoder.latent_dim)
        return decoder(latent, torch.as_tensor(states, dtype=torch.float32)).double().numpy()


def zero_input_ratio(
    decoder: LatentDecoder,
    states: np.ndarray,
    demonstrated_actions: np.ndarray,
    stop: np.ndarray | None = None,
    moving_only: bool = False,
) -> float:
    """Mean distance of φ(0, s) from the stop command over `states`, relative to the median distance of
    the demonstrated actions from it (0: zero input stops); with `moving_only`, the median over the
    demonstrated frames that move (`moving_frames`), which is the same when no frame holds still.

    The stop command is zero, clipped into the action limits (`stop`, default zero): an entry that never
    passes through zero, such as a gripper button held at +1, stops at its nearest demonstrated value.
    """
    stop = np.zeros(demonstrated_actions.shape[-1]) if stop is None else np.asarray(stop, dtype=np.float64)
    distance = np.linalg.norm(demonstrated_actions - stop, axis=-1)
    if moving_only:
        distance = distance[moving_frames(demonstrated_actions, stop)]
    return float(np.linalg.norm(zero_actions(decoder, states) - stop, axis=-1).mean() / np.median(distance))


def joint_indices(env) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the arm's joints in the action (its entries in rad/s) and in the state (the entries of
    the same names), from the env's `vector_features`."""
    action, state = env.vector_features["action"], env.vector_features["agent_pos"]
    in_action = [i for i, unit in enumerate(action.units) if unit == "rad/s"]
    missing = [action.names[i] for i in in_action if action.names[i] not in state.names]
    if not in_action or missing:
        raise ValueError(
            f"{type(env).__name__}: the action needs joint velocities (rad/s) named like the state's joint "
            f"positions; missing from the state: {missing or 'no rad/s entries in the action'}."
        )
    return np.array(in_action), np.array([state.names.index(action.names[i]) for i in in_action])


def motion_speeds(env, states: np.ndarray, actions: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint speed (rad/s, norm over the arm's joints) and tool speed (m/s, the fastest of the points of
    `env.end_effectors`: each planar arm's end effector; a robosuite arm's hand and tool tip) of each
    action at its state, over one control period `dt`."""
    in_action, in_state = joint_indices(env)
    joints = actions[:, in_action]
    following = np.array(states, dtype=np.float64)
    following[:, in_state] += joints * dt
    moved = env.end_effectors(following) - env.end_effectors(np.asarray(states, dtype=np.float64))
    return np.linalg.norm(joints, axis=-1), np.linalg.norm(moved, axis=-1).max(axis=-1) / dt


def zero_input_speeds(
    decoder: LatentDecoder,
    env,
    states: np.ndarray,
    demonstrated_actions: np.ndarray,
    stop: np.ndarray,
    dt: float,
) -> dict[str, float]:
    """Zero input in task terms, at the demonstrated `states` (paired with `demonstrated_actions`):

    - `zero_joint_speed`, `zero_tool_speed`: mean joint speed (rad/s) and tool speed (m/s) under φ(0, s),
      from the env's kinematics (`motion_speeds`);
    - `moving_joint_speed`, `moving_tool_speed`: the median speeds of the demonstrated frames that move;
    - `zero_tool_speed_ratio`: `zero_tool_speed / moving_tool_speed` (0: zero input holds the tool still).
    """
    zero_joint, zero_tool = motion_speeds(env, states, zero_actions(decoder, states), dt)
    moving = moving_frames(demonstrated_actions, stop)
    joint, tool = motion_speeds(env, states[moving], demonstrated_actions[moving], dt)
    result = {
        "zero_joint_speed": float(zero_joint.mean()),
        "zero_tool_speed": float(zero_tool.mean()),
        "moving_joint_speed": float(np.median(joint)),
        "moving_tool_speed": float(np.median(tool)),
    }
    result["zero_tool_speed_ratio"] = result["zero_tool_speed"] / result["moving_tool_speed"]
    return result


def stick_tool_speed(decoder: LatentDecoder, env, states: np.ndarray, deflection: float, dt: float) -> float:
    """Mean tool speed (m/s, `motion_speeds`) at `states` with the stick deflected by `deflection` along
    each of its axes in turn, both ways: at 0.1 it is a tenth of the full-deflection speed for a
    proportional latent, far more with a jump near zero."""
    speeds = []
    for axis in range(decoder.latent_dim):
        for sign in (-1.0, 1.0):
            latent = torch.zeros(len(states), decoder.latent_dim)
            latent[:, axis] = sign * deflection
            with torch.no_grad():
                actions = decoder(latent, torch.as_tensor(states, dtype=torch.float32)).double().numpy()
            speeds.append(motion_speeds(env, states, actions, dt)[1].mean())
    return float(np.mean(speeds))


def stop_command(decoder: LatentDecoder) -> np.ndarray:
    """The decoder's stop command: zero clipped into its action limits."""
    return torch.clamp(torch.zeros_like(decoder.low), decoder.low, decoder.high).double().numpy()


def zero_input_measures(
    decoder: LatentDecoder, env, states: np.ndarray, demonstrated_actions: np.ndarray
) -> dict[str, float]:
    """Every zero-input measure of held-out (state, action) pairs, from the decoder's stop command and the
    env's kinematics: `zero_input_ratio` (relative to all demonstrated frames), `zero_input_moving_ratio`
    (to the moving ones), `moving_fraction` (frames that move) and `zero_input_speeds`."""
    stop = stop_command(decoder)
    return {
        "zero_input_ratio": zero_input_ratio(decoder, states, demonstrated_actions, stop),
        "zero_input_moving_ratio": zero_input_ratio(decoder, states, demonstrated_actions, stop, True),
        "moving_fraction": float(moving_frames(demonstrated_actions, stop).mean()),
        **zero_input_speeds(decoder, env, states, demonstrated_actions, stop, env.dt),
    }


@torch.no_grad()
def reachable_fraction(
    policy: LatentActionPolicy, normalized_states: torch.Tensor, normalized_actions: torch.Tensor
) -> float:
    """Fraction of demonstrations whose latent lies within the stick's range: the input that encodes them
    (the inverse of the stick → latent map, calibration and alignment included) has every |axis| ≤ range.
    Inputs are the policy's normalized condition states and actions."""
    policy.eval()
    latent, _ = policy.model.encode(normalized_states, normalized_actions)
    stick = policy.model.latent_to_stick(latent)
    return float((stick.abs().max(dim=-1).values <= policy.config.latent_range + 1e-6).float().mean())


def proportionality(
    decoder: LatentDecoder,
    states: np.ndarray,
    progress: Callable[[np.ndarray], np.ndarray],
    grid: int = 21,
) -> dict[str, float]:
    """How the task-axis motion of one step follows the stick, at each of `states`.

    `progress(states, latents)` returns the signed task-axis motion of one step from each state under each
    latent. With `grid` inputs evenly spaced in `[-1, 1]`:
    - `monotone_fraction`: fraction of states where the motion is monotone in z (either direction);
    - `max_step_ratio`: the largest step between adjacent grid values relative to the average step, worst
      state (1: evenly spaced; the joystick-ready target is ≤ 2);
    - `zero_slope_ratio`: slope of the motion over the two grid steps around z = 0 relative to the slope
      over the whole range, mean over states (1: linear; ≫ 1: a jump at zero).
    """
    z = np.linspace(-1.0, 1.0, grid)
    moved = progress(np.repeat(states, grid, axis=0), np.tile(z, len(states))[:, None]).reshape(
        len(states), grid
    )
    steps = np.diff(moved, axis=1)
    overall = moved[:, -1] - moved[:, 0]
    monotone = (np.all(steps >= -1e-9, axis=1) | np.all(steps <= 1e-9, axis=1)) & (np.abs(overall) > 1e-12)
    mean_step = np.abs(overall) / (grid - 1)
    worst = np.max(np.abs(steps), axis=1) / np.maximum(mean_step, 1e-12)
    centre = grid // 2
    zero_slope = (moved[:, centre + 1] - moved[:, centre - 1]) / (z[centre + 1] - z[centre - 1])
    overall_slope = overall / (z[-1] - z[0])
    return {
        "monotone_fraction": float(monotone.mean()),
        "max_step_ratio": float(worst.max()),
        "zero_slope_ratio": float(np.mean(zero_slope / np.where(overall_slope == 0, np.nan, overall_slope))),
    }
