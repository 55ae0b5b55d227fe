"""The LeRobot face of every lerobot-latent task: an EnvConfig for LeRobot's CLIs, naming the task's env,
demonstrator and operator view."""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from lerobot_latent.foundations.operator_contract import (
    TASK_ENV_ID,
    OperatorConfig,
    TaskView,
    default_operator_config,
)
from lerobot_latent.foundations.operator_input import BUTTONS, OBS_BUTTONS, OBS_LATENT
from lerobot_latent.foundations.task_contract import Demonstrator, VectorFeature


def check_start_noise(start_noise: float) -> None:
    """Refuse a `--env.start_noise` that is no finite standard deviation >= 0."""
    if not (math.isfinite(start_noise) and start_noise >= 0):
        raise ValueError(
            f"--env.start_noise must be a standard deviation >= 0 (rad), got {start_noise}; 0 starts every "
            "episode as the task does without perturbation."
        )


@dataclass
class LatentTaskConfig(EnvConfig, abc.ABC):
    """Base EnvConfig of our tasks, so `lerobot-latent-record` and `lerobot-eval` share one description.

    Subclasses register themselves with `@EnvConfig.register_subclass("<name>")`, set `features` and
    `features_map` the LeRobot way, name the gymnasium id of the raw task (`task_gym_id`) and extend
    `gym_kwargs` with the task's own arguments (`{**super().gym_kwargs, ...}`).

    LeRobot's `make_env` calls `gym.make(cfg.gym_id, **cfg.gym_kwargs)` and nothing else, so everything an
    evaluation env needs travels in `gym_kwargs`: the raw task's id, the time limit (`max_episode_steps`),
    the render mode and the operator. `gym_id` is one lerobot-latent entry point for every task
    (`lerobot_latent.operators.env.make_task_env`) that makes the raw task and wraps it with its operator.

    Args:
        episode_length: Steps per episode, for recording and for `lerobot-eval` rollouts (the time limit).
        num_episodes: Episodes a dataset holds by default (`--dataset.num_episodes` overrides it).
        render_mode: Render mode of evaluation envs: "rgb_array" (`render()` returns frames, so
            `lerobot-eval` writes videos) or `None`.
        operator: The simulated operator who supplies the joystick input (`--env.operator.type=...`, the
            noisy-rational `rational` by default; `none` for policies that need no input).
        operator_axes: Axes of the operator's stick: the `observation.latent` size (a latent_action
            policy's `latent_dim`).
        num_modes: Modes of the interface the operator drives (the mode button cycles them).
        participant: Seed of the simulated participant. `None`: each env instance takes the seed of its
            first `reset(seed=...)` (lerobot-eval's sub-env i of batch size B, start seed S, is participant
            S + i and keeps its operator for every batch).
        guard: A `latent_action` checkpoint with a guard (`--policy.guard`, docs/guard.md), normally the
            evaluated `--policy.path`: the env keeps a shadow copy of its familiarity model and reports
            its α (which depends on the states alone, so it is the policy's) as `info["guard_alpha"]`.
            `None`: no α in `info`.
    """

    episode_length: int = 100
    num_episodes: int = 100
    render_mode: str | None = "rgb_array"
    operator: OperatorConfig = field(default_factory=default_operator_config)
    operator_axes: int = 1
    num_modes: int = 1
    participant: int | None = None
    guard: str | None = None

    def __post_init__(self):
        if self.render_mode not in (None, "rgb_array"):
            raise ValueError(f"--env.render_mode must be rgb_array or null, got {self.render_mode!r}.")
        if self.operator_axes < 1 or self.num_modes < 1:
            raise ValueError(
                f"--env.operator_axes and --env.num_modes must be positive, got {self.operator_axes} and "
                f"{self.num_modes}."
            )
        latent_features = {
            "latent": PolicyFeature(type=FeatureType.STATE, shape=(self.operator_axes,)),
            "buttons": PolicyFeature(type=FeatureType.STATE, shape=(len(BUTTONS),)),
        }
        if self.has_operator:
            self.features = {**self.features, **latent_features}
            self.features_map = {**self.features_map, "latent": OBS_LATENT, "buttons": OBS_BUTTONS}
        else:
            self.features = {k: v for k, v in self.features.items() if k not in latent_features}
            self.features_map = {k: v for k, v in self.features_map.items() if k not in latent_features}

    @property
    def has_operator(self) -> bool:
        """Whether evaluation envs carry an operator (its input in the observation)."""
        return self.operator.type != "none"

    @property
    def gym_id(self) -> str:
        """The lerobot-latent entry point that makes any task with its operator (see the class docstring)."""
        return TASK_ENV_ID

    @property
    def package_name(self) -> str:
        """Module that registers `gym_id` (imported by LeRobot's `make_env` if needed)."""
        return "lerobot_latent.tasks"

    @property
    @abc.abstractmethod
    def task_gym_id(self) -> str:
        """The gymnasium id of the raw task env (made by `make_task_env`, importing its package lazily)."""

    @property
    def gym_kwargs(self) -> dict:
        """Everything `gym.make(gym_id, ...)` needs; subclasses add the task's own arguments."""
        return {
            "task_id": self.task_gym_id,
            "max_episode_steps": self.episode_length,
            "render_mode": self.render_mode,
            "operator": self.operator if self.has_operator else None,
            "view": self.make_view if self.has_operator else None,
            "operator_axes": self.operator_axes,
            "num_modes": self.num_modes,
            "participant": self.participant,
            "guard": self.guard,
        }

    @property
    @abc.abstractmethod
    def robot_type(self) -> str:
        """LeRobot's `robot_type` written into recorded datasets."""

    @abc.abstractmethod
    def make_demonstrator(self) -> Demonstrator:
        """The scripted demonstrator that records this task."""

    @abc.abstractmethod
    def make_view(self) -> TaskView:
        """What the simulated operator sees of this task (its goal, the watched point, success)."""

    def action_velocity_of(self) -> tuple[int | None, ...] | None:
        """Which action entries are velocities of which `observation.state` entries, for noisy-state
        relabeling (`--policy.relabel_copies`): per action entry, the index of the state entry it is
        the time derivative of (a joint velocity of its joint position), or `None` for an entry that is
        copied as demonstrated (a gripper button). `None` (this default): the task declares nothing,
        and relabeling refuses it."""
        return None

    def vector_features(self, env: gym.Env) -> dict[str, VectorFeature]:
        """Names, units and meaning of the state, action and environment-state vectors, by dataset key
        (`observation.state`, `action`, `observation.environment_state`).

        They come from the environment: `env.unwrapped.vector_features` maps its observation keys
        (`agent_pos`, `environment_state`) and `action` to `VectorFeature`s, renamed here through
        `features_map`. Every task's gymnasium env must provide it.
        """
        described = getattr(env.unwrapped, "vector_features", None)
        if described is None:
            raise TypeError(
                f"{type(env.unwrapped).__name__} has no `vector_features`: a lerobot-latent task's env "
                "must name the entries of its observation vectors and action "
                "(see LatentTaskConfig.vector_features)."
            )
        return {self.features_map.get(key, key): feature for key, feature in described.items()}

    def make_env(self, render_mode: str | None = None, with_operator: bool = False) -> gym.Env:
        """One (non-vectorized) instance of the task's environment, as LeRobot's `make_env` builds it.

        Args:
            render_mode: "rgb_array" to render frames, `None` for none.
            with_operator: Wrap the task with its operator (as `lerobot-eval` does); the raw task otherwise
                (recording, metrics).
        """
        kwargs = {**self.gym_kwargs, "render_mode": render_mode}
        if not with_operator:
            kwargs["operator"] = None
        return gym.make(self.gym_id, disable_env_checker=self.disable_env_checker, **kwargs)
