"""The expert operator's oracle: the exact one-step effect of candidate stick inputs (`OperatorView.effect`).

Only code holding both the interface and the env can answer "what would this input do now?", and in
LeRobot's rollout the env never sees the evaluated policy. So the env wrapper (`OperatorEnv`) loads its
own *shadow* copy of the interface checkpoint (`--env.operator.interface`, loaded with the project's safe
loading) and keeps it in sync by feeding it the same observation stream the evaluated policy sees (every
observation, with the operator's input in it). A probe:

1. asks the shadow for a `branch(n, mode)`: a copy whose episode state (the end_effector policy's mode and
   dwell, shared autonomy's belief) is the shadow's, for `n` candidate rows; the shadow is untouched;
2. runs the candidates through the checkpoint's own processors and the branch, as `lerobot-eval` runs the
   policy, giving the joint velocities they would command this step;
3. turns the actions into the motion of the view's `position` by kinematics (`Kinematics`), restoring
   the env's state exactly.

Kinematics: planar tasks integrate `q ← q + clip(a)·dt`, so the prediction is exact. robosuite tasks
apply `q + q̇·dt` to the arm's joints and run MuJoCo's forward kinematics; the real step runs a
joint-velocity controller with the arm's dynamics, so the motion lags the command when it changes
(docs/operators.md gives the measured error).
"""

from __future__ import annotations

import abc
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from lerobot_latent.foundations.checkpoint_files import refuse_unsafe_processors
from lerobot_latent.foundations.cli import InputMissingError
from lerobot_latent.foundations.operator_contract import TaskView
from lerobot_latent.foundations.operator_input import BUTTONS, CARRIER, operator_observation
from lerobot_latent.foundations.policy_config import load_policy_config

#: The flag that names the interface checkpoint the oracle loads.
INTERFACE_FLAG = "--env.operator.interface"
#: MjData arrays that `mj_kinematics` writes (restored after a probe, with `qpos`).
KINEMATIC_FIELDS = (
    "xpos",
    "xquat",
    "xmat",
    "xipos",
    "ximat",
    "xanchor",
    "xaxis",
    "geom_xpos",
    "geom_xmat",
    "site_xpos",
    "site_xmat",
)


class Kinematics(abc.ABC):
    """Where the view's position would be after one step of each of a batch of actions."""

    @abc.abstractmethod
    def motion(self, env: gym.Env, view: TaskView, actions: np.ndarray) -> np.ndarray:
        """The motion of `view.position(env)` each action `(n, action_dim)` would cause, `(n, k)`; the
        env's state is left exactly as it was."""


class PlanarKinematics(Kinematics):
    """Planar arms: the env's own integration `q ← q + clip(a)·dt` (exact)."""

    def motion(self, env: gym.Env, view: TaskView, actions: np.ndarray) -> np.ndarray:
        q = env.q
        start = np.asarray(view.position(env), dtype=np.float64)
        velocity = np.clip(actions, -env.max_joint_velocity, env.max_joint_velocity)
        try:
            moved = []
            for row in velocity:
                env.q = q + row * env.dt
                moved.append(np.asarray(view.position(env), dtype=np.float64))
        finally:
            env.q = q
        return np.stack(moved) - start


class MujocoKinematics(Kinematics):
    """robosuite tasks: the arm's joints moved by `q̇·dt`, then MuJoCo's forward kinematics."""

    def motion(self, env: gym.Env, view: TaskView, actions: np.ndarray) -> np.ndarray:
        import mujoco

        task = env.task_env
        model, data = task.sim.model._model, task.sim.data._data
        saved = {name: np.array(getattr(data, name)) for name in ("qpos", *KINEMATIC_FIELDS)}
        joints = task.arm_qpos_indexes
        limit = task.max_joint_velocity
        rows = np.vstack([np.zeros(len(joints)), np.clip(actions[:, : len(joints)], -limit, limit)])
        # Equal rows (a switch's dwell, the zero input) move the arm alike: each distinct one is run once.
        distinct, inverse = np.unique(rows, axis=0, return_inverse=True)
        try:
            positions = []
            for row in distinct:
                data.qpos[joints] = saved["qpos"][joints] + row * env.dt
                mujoco.mj_kinematics(model, data)
                positions.append(np.asarray(view.position(env), dtype=np.float64))
        finally:
            for name, value in saved.items():
                getattr(data, name)[...] = value
        moved = np.stack(positions)[inverse.reshape(-1)]
        return moved[1:] - moved[0]


def kinematics_of(env: gym.Env) -> Kinematics:
    """The kinematics of an (unwrapped) task env: planar arms, or a robosuite task."""
    from lerobot_latent.tasks.planar.arm_env import PlanarArmEnv

    if isinstance(env, PlanarArmEnv):
        return PlanarKinematics()
    if hasattr(getattr(env, "task_env", None), "sim"):
        return MujocoKinematics()
    raise ValueError(
        f"The expert operator's oracle has no kinematics for {type(env).__name__} (planar arms and "
        "robosuite tasks only); use --env.operator.type=rational."
    )


def load_interface(path: str | Path | None) -> tuple[Any, Any, Any]:
    """The interface checkpoint at `path` (policy, preprocessor, postprocessor), loaded safely on the CPU."""
    if path is None or str(path) == "":
        raise ValueError(
            f"The expert operator needs the checkpoint of the interface it drives: pass "
            f"{INTERFACE_FLAG}=<pretrained_model folder> (the same folder as --policy.path)."
        )
    folder = Path(path)
    if not (folder / "config.json").is_file():
        raise InputMissingError(
            f"{INTERFACE_FLAG}={path}: no policy checkpoint there (no config.json); pass the "
            "pretrained_model folder of the evaluated policy (the same folder as --policy.path)."
        )
    refuse_unsafe_processors(folder)
    config = load_policy_config(folder)
    config.device = "cpu"
    policy = get_policy_class(config.type).from_pretrained(folder, config=config).eval()
    if not hasattr(policy, "branch"):
        raise ValueError(
            f"{INTERFACE_FLAG}={path}: a {config.type!r} policy cannot be probed (it has no `branch`); the "
            "expert operator drives the latent_action, end_effector and shared_autonomy interfaces."
        )
    preprocessor, postprocessor = make_pre_post_processors(policy_cfg=config, pretrained_path=str(folder))
    return policy, preprocessor, postprocessor


def batched(observation: dict[str, Any], rows: int) -> dict[str, Any]:
    """`rows` copies of one env observation, stacked as a vector env batches them (nested dicts too)."""
    return {
        key: batched(value, rows) if isinstance(value, dict) else np.repeat(np.asarray(value)[None], rows, 0)
        for key, value in observation.items()
    }


class InterfaceOracle:
    """The one-step effect of stick inputs through a shadow copy of the interface (module docstring).

    Args:
        path: The interface checkpoint (`--env.operator.interface`).
        env: The unwrapped task env.
        view: The task's view (its `position(env)` is what the effect moves).
    """

    def __init__(self, path: str | Path | None, env: gym.Env, view: TaskView):
        self.policy, self.preprocessor, self.postprocessor = load_interface(path)
        self.env, self.view = env, view
        self.kinematics = kinematics_of(env)

    def reset(self) -> None:
        """A new episode: the shadow's state is cleared, as `lerobot-eval` resets the policy."""
        self.policy.reset()

    @torch.no_grad()
    def _actions(self, policy: Any, observation: dict[str, Any]) -> np.ndarray:
        """The env actions `policy` gives for a batch of env observations (as `lerobot-eval` runs it)."""
        batch = self.preprocessor(preprocess_observation(observation))
        return self.postprocessor(policy.select_action(batch)).cpu().numpy().astype(np.float64)

    def observe(self, observation: dict[str, Any]) -> None:
        """Feed the shadow the observation the evaluated policy is about to act on (with the input)."""
        self._actions(self.policy, batched(observation, 1))

    def effect(self, observation: dict[str, Any], latents: np.ndarray, mode: int) -> np.ndarray:
        """The motion of the view's position `(n, k)` that each stick input `(n, axes)` would cause in
        interface mode `mode`, from the current state (`observation`: the env's, without the operator's
        input), with no button pressed. Neither the env nor the shadow changes."""
        latents = np.atleast_2d(np.asarray(latents, dtype=np.float32))
        rows = len(latents)
        raw = {key: value for key, value in observation.items() if key not in (CARRIER, "latent", "buttons")}
        batch = {
            **batched(raw, rows),
            **operator_observation(latents, np.zeros((rows, len(BUTTONS)), dtype=np.float32)),
        }
        actions = self._actions(self.policy.branch(rows, mode), batch)
        return self.kinematics.motion(self.env, self.view, actions)
