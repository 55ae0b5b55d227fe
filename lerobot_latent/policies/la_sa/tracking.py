"""The belief over goals and the assistance of `la_sa`, from `shared_autonomy`'s parts.

`GoalTracker` keeps one belief per episode of a batch and updates it with `shared_autonomy`'s Bayesian
update (`update_belief`), fed with the controlled point's motion since the previous step, (p_t − p_{t−1})·fps
(zero at an episode's first step), in every direction. The same tracker runs over the demonstrations in
training (`demonstration_beliefs`) and over the robot's motion at run time, so the decoder is trained on
the beliefs it will see. `assistance` is the belief-weighted assistive twist of `shared_autonomy`
(`assistive_velocity`, target `expected`) through the `end_effector` arm model's damped pseudo-inverse.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from lerobot.utils.constants import OBS_STATE

from lerobot_latent.policies.end_effector.arm_models import joint_velocity
from lerobot_latent.policies.shared_autonomy.belief import assistive_velocity, update_belief
from lerobot_latent.policies.shared_autonomy.configuration_shared_autonomy import SharedAutonomyConfig
from lerobot_latent.policies.shared_autonomy.modeling_shared_autonomy import SharedAutonomyPolicy


def confidence(belief: np.ndarray, kind: str) -> np.ndarray:
    """Confidence in [0, 1] of each belief row `(batch, G)`: `max` or `entropy` (`LaSaConfig.confidence`)."""
    goals = belief.shape[-1]
    if goals == 1:
        return np.ones(len(belief))
    if kind == "max":
        value = (belief.max(axis=-1) - 1.0 / goals) / (1.0 - 1.0 / goals)
    else:
        entropy = -np.sum(belief * np.log(np.maximum(belief, 1e-300)), axis=-1)
        value = 1.0 - entropy / np.log(goals)
    return np.clip(value, 0.0, 1.0)


class GoalTracker:
    """Beliefs over goals of a batch of episodes, and the assistance toward them (module docstring).

    Args:
        config: The `shared_autonomy` settings (`LaSaConfig.assistance_config()`, with features).
    """

    def __init__(self, config: SharedAutonomyConfig):
        self.interface = SharedAutonomyPolicy(config)
        self.config = self.interface.config
        self.belief = np.zeros((0, config.num_goals))
        self.last_point = np.zeros((0, config.linear_dim))

    def reset(self) -> None:
        """New episodes: uniform beliefs, no previous point."""
        self.belief = np.zeros((0, self.config.num_goals))
        self.last_point = np.zeros((0, self.config.linear_dim))

    def branch(self, rows: int) -> GoalTracker:
        """A copy whose state is row 0's, repeated `rows` times (this tracker unchanged)."""
        branch = copy.copy(self)
        branch.belief, branch.last_point = (
            np.repeat(state[:1], rows, axis=0) if len(state) else state.copy()
            for state in (self.belief, self.last_point)
        )
        return branch

    def goals(self, rows: np.ndarray) -> np.ndarray:
        """Goal positions plus the hover offset, `(batch, G, d)`, from `goal_key` rows (state units)."""
        config, d = self.config, self.config.linear_dim
        goals = rows[:, config.goal_start : config.goal_start + config.num_goals * d]
        return goals.reshape(len(rows), config.num_goals, d) + np.asarray(config.hover)

    def points(self, joints: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """The controlled point of every valid row (zero elsewhere), `(batch, d)`."""
        points = np.zeros((len(joints), self.config.linear_dim))
        for row in np.flatnonzero(valid):
            points[row] = self.interface.arm.point(joints[row, : self.config.n_joints])
        return points

    def step(self, joints: np.ndarray, goal_rows: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Update the beliefs of the valid rows with the point's motion since the previous step; returns
        the beliefs `(batch, G)` (a copy)."""
        config = self.config
        rows = len(valid)
        if self.belief.shape[0] != rows:
            self.belief = np.full((rows, config.num_goals), 1.0 / config.num_goals)
            self.last_point = np.full((rows, config.linear_dim), np.nan)
        points = self.points(joints, valid)
        moved = valid & np.isfinite(self.last_point).all(-1)
        velocity = np.where(moved[:, None], (points - np.nan_to_num(self.last_point)) * config.fps, 0.0)
        goals = np.where(valid[:, None, None], self.goals(np.nan_to_num(goal_rows)), 0.0)
        updated = update_belief(
            self.belief,
            velocity,
            points,
            goals,
            np.ones_like(points),
            config.belief_rationality,
            1.0 / config.fps,
            config.linear_speed,
            config.belief_floor,
        )
        self.belief = np.where(valid[:, None], updated, self.belief)
        self.last_point = np.where(valid[:, None], points, self.last_point)
        return self.belief.copy()

    def assistance(self, joints: np.ndarray, goal_rows: np.ndarray, belief: np.ndarray, valid: np.ndarray):
        """Joint velocities `(batch, n_joints)` of the belief-weighted assistive twist (zero for invalid
        rows): J⁺(q)·Σ_g b(g)·v_g, orientation held, within `max_joint_velocity`."""
        config = self.config
        points = self.points(joints, valid)
        linear = assistive_velocity(
            belief,
            points,
            self.goals(np.nan_to_num(goal_rows)),
            config.assist_gain,
            config.linear_speed,
            "expected",
        )
        twist = np.zeros((len(valid), len(self.interface.components)))
        twist[:, : config.linear_dim] = linear
        q_dot = np.zeros((len(valid), config.n_joints))
        for row in np.flatnonzero(valid):
            jac = self.interface.arm.jacobian(joints[row, : config.n_joints])
            q_dot[row] = joint_velocity(jac, twist[row], config.damping, config.max_joint_velocity)
        return np.where(np.isfinite(q_dot).all(-1, keepdims=True), q_dot, 0.0)


def demonstration_beliefs(tracker: GoalTracker, root: str | Path) -> np.ndarray:
    """The belief at every frame of the LeRobotDataset at `root`, indexed by the frames' global `index`
    (`(max index + 1, G)`; rows of missing indices are uniform): the tracker run over each episode."""
    config = tracker.config
    files = sorted(Path(root).glob("data/*/*.parquet"))
    if not files:
        raise ValueError(f"--policy.type=la_sa: no data files under {root}/data to compute the beliefs from.")
    columns = [OBS_STATE, config.goal_key, "episode_index", "index"]
    tables = [pq.read_table(file, columns=columns) for file in files]

    def column(name: str) -> np.ndarray:
        parts = [t.column(name).to_numpy(zero_copy_only=False) for t in tables]
        return np.concatenate([np.stack(p) if p.dtype == object else p for p in parts])

    states, goal_rows = column(OBS_STATE).astype(np.float64), column(config.goal_key).astype(np.float64)
    episodes, index = column("episode_index"), column("index").astype(np.int64)
    beliefs = np.full((index.max() + 1, config.num_goals), 1.0 / config.num_goals)
    for episode in np.unique(episodes):
        frames = np.flatnonzero(episodes == episode)
        frames = frames[np.argsort(index[frames])]
        tracker.reset()
        for frame in frames:
            valid = np.isfinite(states[frame]).all() & np.isfinite(goal_rows[frame]).all()
            beliefs[index[frame]] = tracker.step(
                states[frame][None], goal_rows[frame][None], np.array([valid])
            )[0]
    tracker.reset()
    return beliefs
