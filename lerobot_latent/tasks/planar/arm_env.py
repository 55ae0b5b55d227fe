"""Shared base of the planar simulations: joint-position state, joint-velocity action, s' = s + a·dt."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import lerobot_latent.tasks.planar.kinematics as kinematics
from lerobot_latent.foundations.task_contract import VectorFeature


class PlanarArmEnv(gym.Env):
    """One or more planar arms with revolute joints and equal links, integrated as `q ← q + a·dt`.

    Observation: `{"agent_pos": q}` (all arms' joint positions, concatenated). Action: joint velocities,
    clipped to `±max_joint_velocity`. Subclasses define the task: the initial-state distribution
    (`sample_initial_state`), `task_error` (reward is its negative) and the success tolerance. With
    `start_noise > 0`, Gaussian noise perturbs every joint of the sampled start (perturbed starts, off the
    task's own start distribution: Sine's end effector then starts off the wave).

    Args:
        n_joints: Joints per arm (5 in the paper).
        n_arms: Number of arms (2 for Rotate).
        link_length: Length of every link.
        bases: Base position of each arm, shape `(n_arms, 2)`.
        dt: Integration step, in seconds (the dataset's 1/fps).
        max_joint_velocity: Symmetric joint-velocity limit, rad/s.
        success_tolerance: Task error under which a state counts as solved.
        start_noise: Standard deviation (rad) of the Gaussian noise added to every joint of the sampled
            start (0: the task's own start distribution).
        render_mode: `None` or `"rgb_array"`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        n_joints: int = 5,
        n_arms: int = 1,
        link_length: float = 1.0,
        bases: np.ndarray | None = None,
        dt: float = 0.1,
        max_joint_velocity: float = 1.0,
        success_tolerance: float = 0.05,
        start_noise: float = 0.0,
        render_mode: str | None = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        if not (np.isfinite(start_noise) and start_noise >= 0):
            raise ValueError(f"start_noise must be a finite standard deviation >= 0 rad, got {start_noise}.")
        self.start_noise = float(start_noise)
        self.n_joints = n_joints
        self.n_arms = n_arms
        self.link_length = link_length
        self.bases = np.zeros((n_arms, 2)) if bases is None else np.asarray(bases, dtype=np.float64)
        self.dt = dt
        self.max_joint_velocity = max_joint_velocity
        self.success_tolerance = success_tolerance
        self.render_mode = render_mode
        dim = n_joints * n_arms
        self.observation_space = gym.spaces.Dict(
            {"agent_pos": gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)}
        )
        self.action_space = gym.spaces.Box(
            -max_joint_velocity, max_joint_velocity, shape=(dim,), dtype=np.float32
        )
        self.q = np.zeros(dim)
        self._kept_end_effectors: tuple[tuple[str, bytes], np.ndarray] | None = None

    # --- task hooks -------------------------------------------------------------------------------
    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def task_error(self, q: np.ndarray) -> float:
        raise NotImplementedError

    # --- gymnasium API ----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode. `options={"state": q}` starts from a given joint configuration (never
        perturbed); otherwise from `sample_initial_state`, perturbed by `start_noise`."""
        super().reset(seed=seed)
        if options and "state" in options:
            self.q = self._validated(
                options["state"], "options['state']", self.observation_space["agent_pos"]
            )
        else:
            self.q = self.sample_initial_state(self.np_random)
            if self.start_noise > 0:
                self.q = self.q + self.np_random.normal(0.0, self.start_noise, size=self.q.shape)
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        velocity = self._validated(action, "action", self.action_space)
        velocity = np.clip(velocity, -self.max_joint_velocity, self.max_joint_velocity)
        self.q = self.q + velocity * self.dt
        info = self._info()
        return self._observation(), -info["task_error"], False, False, info

    @property
    def joint_names(self) -> list[str]:
        """`joint_0..` from base to tip; with two arms `left_joint_*` then `right_joint_*`."""
        arms = (
            [""]
            if self.n_arms == 1
            else ["left_", "right_"]
            if self.n_arms == 2
            else [f"arm{i}_" for i in range(self.n_arms)]
        )
        return [f"{arm}joint_{j}" for arm in arms for j in range(self.n_joints)]

    @property
    def vector_features(self) -> dict[str, VectorFeature]:
        """What `agent_pos` and the action hold (see `LatentTaskConfig.vector_features`)."""
        angles = "joint angles (joint_0 from the +x axis, each next one relative to the previous link)"
        return {
            "agent_pos": VectorFeature.uniform(angles, self.joint_names, "rad"),
            "action": VectorFeature.uniform("joint velocities", self.joint_names, "rad/s"),
        }

    def arm_joints(self, q: np.ndarray | None = None) -> np.ndarray:
        """Joint positions split per arm, shape `(..., n_arms, n_joints)`."""
        q = self.q if q is None else np.asarray(q)
        return q.reshape(*q.shape[:-1], self.n_arms, self.n_joints)

    def end_effectors(self, q: np.ndarray | None = None) -> np.ndarray:
        """End-effector position of each arm, shape `(..., n_arms, 2)` (a new array). Those of the
        current state are kept until the state changes: the operator wrapper reads them twice a step."""
        if q is not None:
            return kinematics.end_effector(self.arm_joints(q), self.link_length, self.bases[:, None, :])
        key = (self.q.dtype.str, self.q.tobytes())
        kept = self._kept_end_effectors
        if kept is None or kept[0] != key:
            positions = kinematics.end_effector(self.arm_joints(), self.link_length, self.bases[:, None, :])
            kept = self._kept_end_effectors = (key, positions)
        return kept[1].copy()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from lerobot_latent.tasks.planar.rendering import render_arms

        return render_arms(self)

    # --- helpers ----------------------------------------------------------------------------------
    def _validated(self, value: Any, name: str, space: gym.spaces.Box) -> np.ndarray:
        array = None if value is None else np.asarray(value)
        if array is None or array.dtype.kind not in "fiu":
            got = "None" if array is None else f"{array.dtype} values"
            raise TypeError(f"{name} must be a real array of shape {space.shape}, got {got}.")
        array = array.astype(np.float64)
        if array.shape != space.shape:
            raise ValueError(f"{name} must have shape {space.shape}, got {array.shape}.")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite, got {array}.")
        return array

    def _observation(self) -> dict[str, np.ndarray]:
        return {"agent_pos": self.q.astype(np.float32)}

    def _info(self) -> dict[str, Any]:
        error = float(self.task_error(self.q))
        return {"task_error": error, "is_success": error < self.success_tolerance}
