"""Goal inference and assistance of shared autonomy (Dragan & Srinivasa 2013; Javdani et al. 2018).

The robot keeps a belief `b(g)` over a discrete set of goals. The human is modelled as noisily rational
(Boltzmann): a commanded velocity `u` is the more likely under goal `g` the better it points at `g`,

    P(u | g) ∝ exp(β · dt · (|u| / v_max) · cos∠(u, g − p)),

where the angle is taken in the components the current mode drives (an input in the (x, y) mode says
nothing about height), `p` is the controlled point, `β` the rationality per second of full-deflection
input, and `dt` the control period. Zero input is no evidence. Bayes' rule gives the update; mixing with
`floor` of the uniform distribution keeps every goal recoverable when the person changes their mind.

The assistive action drives the controlled point towards the goal with a proportional law saturated at
`v_max`, either towards the most likely goal (`argmax`, Dragan & Srinivasa) or as the belief-weighted
mean of the per-goal actions (`expected`, a first-order form of Javdani's hindsight optimization: with an
uninformed belief it heads for the goals' middle instead of an arbitrary one).
"""

from __future__ import annotations

import numpy as np

ASSIST_TARGETS = ("argmax", "expected")


def update_belief(
    belief: np.ndarray,
    velocity: np.ndarray,
    point: np.ndarray,
    goals: np.ndarray,
    driven: np.ndarray,
    rationality: float,
    dt: float,
    max_speed: float,
    floor: float,
) -> np.ndarray:
    """One Bayesian update of a batch of beliefs.

    Args:
        belief: Current beliefs, shape `(batch, n_goals)`, rows summing to 1.
        velocity: The human's commanded linear velocities, shape `(batch, d)`.
        point: Controlled points, shape `(batch, d)`.
        goals: Goal positions, shape `(batch, n_goals, d)`.
        driven: Which of the `d` components the human's current mode drives, shape `(batch, d)`.
        rationality: β, per second of full-deflection input.
        dt: Control period, s.
        max_speed: Speed of a full-deflection input, m/s.
        floor: Weight of the uniform distribution mixed into the posterior.
    """
    to_goal = (goals - point[:, None, :]) * driven[:, None, :]
    speed = np.linalg.norm(velocity, axis=-1)
    distance = np.linalg.norm(to_goal, axis=-1)
    cosine = np.einsum("bgd,bd->bg", to_goal, velocity) / np.maximum(speed[:, None] * distance, 1e-9)
    evidence = rationality * dt * np.minimum(speed / max_speed, 1.0)[:, None] * cosine
    log_posterior = np.log(np.maximum(belief, 1e-300)) + evidence
    posterior = np.exp(log_posterior - log_posterior.max(axis=-1, keepdims=True))
    posterior /= posterior.sum(axis=-1, keepdims=True)
    return (1.0 - floor) * posterior + floor / belief.shape[-1]


def assistive_velocity(
    belief: np.ndarray, point: np.ndarray, goals: np.ndarray, gain: float, max_speed: float, target: str
) -> np.ndarray:
    """Linear velocity of the assistive action, shape `(batch, d)` (see the module docstring).

    Args:
        belief: Beliefs, shape `(batch, n_goals)`.
        point: Controlled points, shape `(batch, d)`.
        goals: Goal positions, shape `(batch, n_goals, d)`.
        gain: Proportional gain towards a goal, 1/s.
        max_speed: Speed limit of the assistive action, m/s.
        target: `argmax` or `expected`.
    """
    per_goal = gain * (goals - point[:, None, :])
    norm = np.linalg.norm(per_goal, axis=-1, keepdims=True)
    per_goal = per_goal / np.maximum(1.0, norm / max_speed)
    if target == "argmax":
        return per_goal[np.arange(len(belief)), np.argmax(belief, axis=-1)]
    if target == "expected":
        return np.einsum("bg,bgd->bd", belief, per_goal)
    raise ValueError(f"--policy.assist_target must be one of {ASSIST_TARGETS}, got {target!r}.")
