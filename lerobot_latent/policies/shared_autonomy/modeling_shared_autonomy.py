"""Shared autonomy by policy blending as a LeRobot policy (see `SharedAutonomyConfig`).

human twist v_h = the `end_effector` mode mapping of the stick
belief b ← Bayes(b, v_h, controlled point, goals)          (once per step, per episode)
v = (1 - α) v_h + α v_a(b),  q̇ = J⁺_λ(q) v                   (v_a: towards the believed goal)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lerobot_latent.policies.end_effector.modeling_end_effector import EndEffectorPolicy, RowCache, to_rows
from lerobot_latent.policies.shared_autonomy.belief import assistive_velocity, update_belief
from lerobot_latent.policies.shared_autonomy.configuration_shared_autonomy import SharedAutonomyConfig


class SharedAutonomyPolicy(EndEffectorPolicy):
    """The `end_effector` interface plus goal inference and blending with an assistive action."""

    config_class = SharedAutonomyConfig
    name = "shared_autonomy"

    def __init__(self, config: SharedAutonomyConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config, dataset_stats=dataset_stats, dataset_meta=dataset_meta, **kwargs)
        #: The belief of every episode of the batch over the goals, shape `(batch, num_goals)`.
        self.belief = np.zeros((0, config.num_goals))

    def reset(self) -> None:
        """Start new episodes: modes back to 0, beliefs back to uniform."""
        super().reset()
        self.belief = np.zeros((0, self.config.num_goals))

    def branch(self, rows: int, mode: int | None = None) -> SharedAutonomyPolicy:
        """Adds row 0's belief, repeated `rows` times (the uniform prior if there is none yet)."""
        branch = super().branch(rows, mode)
        branch.belief = np.repeat(self.belief[:1], rows, axis=0) if len(self.belief) else self.belief.copy()
        return branch

    def read_inputs(self, batch: dict[str, Any]) -> dict[str, np.ndarray]:
        """Adds `goals`, shape `(batch, num_goals, d)`: the goal positions plus the hover offset."""
        inputs = super().read_inputs(batch)
        config = self.config
        if config.goal_key not in batch:
            raise KeyError(
                f"The shared_autonomy policy reads its goals from '{config.goal_key}', but the batch only "
                f"has {sorted(batch)}."
            )
        width = config.input_features[config.goal_key].shape[0]
        rows = to_rows(batch[config.goal_key], config.goal_key, width)
        d = config.linear_dim
        goals = rows[:, config.goal_start : config.goal_start + config.num_goals * d]
        inputs["goals"] = goals.reshape(len(rows), config.num_goals, d) + np.asarray(config.hover)
        if len(rows) != len(inputs["state"]):
            raise ValueError(f"'{config.goal_key}' has {len(rows)} rows, the state {len(inputs['state'])}.")
        return inputs

    def command_twist(self, inputs: dict[str, np.ndarray], valid: np.ndarray) -> np.ndarray:
        """The blended twist of every row; also updates the beliefs of the valid rows."""
        config = self.config
        human = super().command_twist(inputs, valid)
        batch_size, d = len(valid), config.linear_dim
        if self.belief.shape[0] != batch_size:
            self.belief = np.full((batch_size, config.num_goals), 1.0 / config.num_goals)
        points = np.zeros((batch_size, d))
        point = RowCache(self.arm.point)
        for row in np.flatnonzero(valid):
            points[row] = point(inputs["state"][row, : config.n_joints])
        goals = np.where(valid[:, None, None], inputs["goals"], 0.0)
        updated = update_belief(
            self.belief,
            human[:, :d],
            points,
            goals,
            self.switcher.driven()[:, :d],
            config.belief_rationality,
            1.0 / config.fps,
            config.linear_speed,
            config.belief_floor,
        )
        self.belief = np.where(valid[:, None], updated, self.belief)
        assistive = np.zeros_like(human)
        assistive[:, :d] = assistive_velocity(
            self.belief, points, goals, config.assist_gain, config.linear_speed, config.assist_target
        )
        alpha = config.assist_weight
        blended = (1.0 - alpha) * human + alpha * assistive
        return np.where(self.switcher.moving[:, None], blended, 0.0)
