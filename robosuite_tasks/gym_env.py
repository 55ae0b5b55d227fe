"""Gymnasium view of an assistive robosuite task, with LeRobot's observation keys."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import robosuite
from robosuite import macros
from robosuite.utils.binding_utils import MjRenderContextOffscreen

from robosuite_tasks.assistive_env import AssistiveEnv
from robosuite_tasks.descriptions import VectorLayout

#: The Panda's arm joints, named as in its robosuite model and in LeRobot datasets of the Panda.
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


def available_tasks() -> list[str]:
    """Names of the assistive tasks registered with robosuite."""
    from robosuite.environments.base import REGISTERED_ENVS

    return sorted(name for name, cls in REGISTERED_ENVS.items() if issubclass(cls, AssistiveEnv))


class AssistiveTaskEnv(gym.Env):
    """An `AssistiveEnv` as a gymnasium env, as LeRobot's `lerobot-eval` and our recorder expect it.

    Observation (a dict):
        - `agent_pos`: the 7 arm joint positions (rad) and the gripper opening (m), float32, shape (8,).
        - `environment_state`: the task's object and goal context (`AssistiveEnv.task_state`), float32.
        - `pixels`: only with `camera_name`: `{camera_name: uint8 image (H, W, 3)}`.

    The hidden goal is never observed: `info["goal"]` (named by `goal_names`) and `info["task"]` carry it
    for recorders and simulated operators. `info["is_success"]` is set on every step, and episodes are
    truncated after `episode_length` steps (also exposed as `_max_episode_steps`).

    Action: float32 shape (8,): the 7 arm joint velocities (rad/s, within ±`max_joint_velocity`) and the
    gripper button (+1 closed, -1 open). Actions of the wrong shape, or with non-finite entries, raise
    `ValueError` before the simulation is touched.

    Args:
        task: robosuite name of the task (see `available_tasks()`).
        episode_length: Steps per episode.
        control_freq: Control rate, Hz.
        camera_name: Camera rendered into `pixels` (e.g. "agentview"); `None` for no image.
        image_size: Height and width of `pixels` and of `render()` frames.
        render_mode: `None` or "rgb_array" (`render()` returns the camera of `camera_name`, else
            agentview).
        seed: Seed of the first episode (later `reset(seed=...)` calls override it).
        **task_kwargs: Task parameters forwarded to the robosuite environment.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str,
        episode_length: int = 100,
        control_freq: int = 20,
        camera_name: str | None = None,
        image_size: int = 128,
        render_mode: str | None = None,
        seed: int | None = None,
        **task_kwargs: Any,
    ):
        if task not in available_tasks():
            raise ValueError(f"Unknown assistive task {task!r}. Available tasks: {available_tasks()}.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        if episode_length <= 0:
            raise ValueError(f"episode_length must be positive, got {episode_length}.")
        self.camera_name = camera_name
        self.image_size = image_size
        self.render_mode = render_mode
        self.render_camera = camera_name or "agentview"
        self._max_episode_steps = episode_length
        #: Control period, s.
        self.dt = 1.0 / control_freq
        self.metadata = {**self.metadata, "render_fps": control_freq}
        self.task_env: AssistiveEnv = robosuite.make(
            task,
            control_freq=control_freq,
            horizon=episode_length,
            use_camera_obs=camera_name is not None,
            has_offscreen_renderer=camera_name is not None,
            camera_names=self.render_camera,
            camera_heights=image_size,
            camera_widths=image_size,
            seed=seed,
            **task_kwargs,
        )
        self.goal_names = self.task_env.goal_names
        self._steps = 0
        #: Bound of the arm's joint-velocity actions, rad/s.
        self.max_joint_velocity = limit = self.task_env.max_joint_velocity
        self.action_space = gym.spaces.Box(
            low=np.array([-limit] * 7 + [-1.0], dtype=np.float32),
            high=np.array([limit] * 7 + [1.0], dtype=np.float32),
        )
        spaces = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float32),
            "environment_state": gym.spaces.Box(
                -np.inf, np.inf, shape=self.task_env.task_state().shape, dtype=np.float32
            ),
        }
        if camera_name is not None:
            image = gym.spaces.Box(0, 255, shape=(image_size, image_size, 3), dtype=np.uint8)
            spaces["pixels"] = gym.spaces.Dict({camera_name: image})
        self.observation_space = gym.spaces.Dict(spaces)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.task_env.rng = np.random.default_rng(seed)
        self.task_env.episode_seed = seed
        self._steps = 0
        observation = self._observation(self.task_env.reset())
        return observation, self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        action = self._validated_action(action)
        raw, reward, _, _ = self.task_env.step(action)
        self._steps += 1
        truncated = self._steps >= self._max_episode_steps
        return self._observation(raw), float(reward), False, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """The `render_camera` image (uint8, rows top-down) with `render_mode="rgb_array"`, else `None`.

        The off-screen (EGL) renderer is created at the first call, so envs that never render stay cheap.
        """
        if self.render_mode != "rgb_array":
            return None
        sim = self.task_env.sim
        if sim._render_context_offscreen is None:
            context = MjRenderContextOffscreen(sim, device_id=self.task_env.render_gpu_device_id)
            context.vopt.geomgroup[0] = 1 if self.task_env.render_collision_mesh else 0
            context.vopt.geomgroup[1] = 1 if self.task_env.render_visual_mesh else 0
        image = sim.render(camera_name=self.render_camera, height=self.image_size, width=self.image_size)
        return np.ascontiguousarray(image[::-1])

    def close(self) -> None:
        self.task_env.close()

    def end_effectors(self, q: np.ndarray) -> np.ndarray:
        """World positions of the hand (the grip site) and of the tool tip (`AssistiveEnv.tool_tip_site`)
        if the arm stood at each of the `agent_pos` rows `q` `(..., 8)`: shape `(..., 2, 3)` (forward
        kinematics; the simulation state is restored). Both, because a tool may turn about its tip (Pour
        tilts the cup about its lip), and then the hand is what moves."""
        q = np.asarray(q, dtype=np.float64)
        task = self.task_env
        points = [
            [task.site_position_at(row[:7], site) for site in (task.grip_site, task.tool_tip_site)]
            for row in q.reshape(-1, q.shape[-1])
        ]
        return np.array(points).reshape(*q.shape[:-1], 2, 3)

    @property
    def vector_features(self) -> dict[str, VectorLayout]:
        """What `agent_pos`, `environment_state` and the action hold (see
        `LatentTaskConfig.vector_features`); the environment state is described by the task."""
        task_state = getattr(self.task_env, "task_state_feature", None)
        if task_state is None:
            raise TypeError(
                f"{type(self.task_env).__name__} has no `task_state_feature`: name the entries of its "
                "task_state() (a VectorLayout, by object and axis) next to it."
            )
        return {
            "agent_pos": VectorLayout.of("arm joint positions", ARM_JOINTS, "rad")
            + VectorLayout.from_names(
                "the gripper opening (distance between the fingers)", ("gripper_opening",), ("m",)
            ),
            "environment_state": task_state,
            "action": VectorLayout.of("arm joint velocities", ARM_JOINTS, "rad/s")
            + VectorLayout.from_names(
                "the gripper button (+1 closes, -1 opens)", ("gripper_button",), ("1",)
            ),
        }

    # --- helpers ----------------------------------------------------------------------------------
    def _validated_action(self, action: Any) -> np.ndarray:
        shape, meaning = self.action_space.shape, "7 arm joint velocities in rad/s, then the gripper command"
        array = None if action is None else np.asarray(action)
        if array is None or array.dtype.kind not in "fiu":
            got = "None" if array is None else f"{array.dtype} values"
            raise TypeError(
                f"Action must be a real array of shape {shape} ({meaning}), got {got}; the simulation was "
                "not stepped."
            )
        if array.shape != shape:
            raise ValueError(f"Action must have shape {shape} ({meaning}), got shape {array.shape}.")
        array = array.astype(np.float64)
        if not np.all(np.isfinite(array)):
            raise ValueError(f"Action must be finite, got {array}; the simulation was not stepped.")
        return array

    def _observation(self, raw: dict[str, np.ndarray]) -> dict[str, Any]:
        agent_pos = np.append(self.task_env.arm_qpos(), self.task_env.gripper_opening()).astype(np.float32)
        observation = {"agent_pos": agent_pos, "environment_state": raw["task_state"].astype(np.float32)}
        if self.camera_name is not None:
            image = raw[f"{self.camera_name}_image"]
            if macros.IMAGE_CONVENTION == "opengl":  # robosuite's default: rows bottom-up
                image = image[::-1]
            observation["pixels"] = {self.camera_name: np.ascontiguousarray(image)}
        return observation

    def _info(self) -> dict[str, Any]:
        return {
            "is_success": bool(self.task_env._check_success()),
            "goal": self.task_env.goal,
            "task": self.task_env.task_description,
            **self.task_env.task_metrics(),
        }
