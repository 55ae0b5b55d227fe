"""What every lerobot-latent task provides: an EnvConfig for LeRobot's CLIs and a scripted demonstrator."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from lerobot_latent.interfaces.operator_input import BUTTONS, OBS_BUTTONS, OBS_LATENT
from lerobot_latent.operators.base import OperatorConfig
from lerobot_latent.operators.env import TASK_ENV_ID, default_operator_config


@dataclass(frozen=True)
class VectorFeature:
    """What one vector feature of a recorded dataset holds: LeRobot's `names` in `info.json`, and the
    dataset card's description and per-entry units.

    Attributes:
        description: What the vector is, in a few words (e.g. "arm joint positions and gripper opening").
        names: Name of each entry, in order, as LeRobot datasets name them (`panda_joint1`, `fork_tip_x`).
        units: Unit of each entry (`"rad"`, `"m"`, `"rad/s"`; `"1"` for a pure number or a ±1 code).
    """

    description: str
    names: tuple[str, ...]
    units: tuple[str, ...]

    def __post_init__(self):
        if len(self.units) != len(self.names):
            raise ValueError(
                f"{len(self.names)} names but {len(self.units)} units: {self.names}, {self.units}."
            )

    @classmethod
    def uniform(cls, description: str, names: tuple[str, ...] | list[str], unit: str) -> VectorFeature:
        """All entries in the same unit."""
        return cls(description, tuple(names), (unit,) * len(names))

    def __add__(self, other: VectorFeature) -> VectorFeature:
        """The concatenation of two vectors (descriptions joined by "and")."""
        return VectorFeature(
            f"{self.description} and {other.description}", self.names + other.names, self.units + other.units
        )


@dataclass(frozen=True)
class EpisodeSpec:
    """What a demonstrator decided for one episode (or, from `Demonstrator.step_spec`, for one step).

    Attributes:
        task: Natural-language task string stored with every frame (LeRobot's `task`).
        goal: The hidden goal or style parameters, stored as the `goal` feature so that analysis never has
            to re-simulate. Never part of the policy's observation.
    """

    task: str
    goal: np.ndarray


class Demonstrator(abc.ABC):
    """A scripted expert: one instance records many episodes, one `reset` per episode.

    The recorder calls `reset` once per episode, then, at every step, `act(observation)` followed by
    `step_spec()`, and stores with that step's frame the task string and the goal of `step_spec()`, or of
    the episode's `EpisodeSpec` when it returns `None`. A demonstrator whose intent changes within an
    episode (Sine reverses at the wave's ends) returns the spec of what the step just acted did, so every
    frame's label describes its own action. `goal_names` and `goal_units` describe the `goal` vector.
    """

    #: Names of the entries of `EpisodeSpec.goal`, in order.
    goal_names: tuple[str, ...] = ()
    #: Unit of each entry of `EpisodeSpec.goal` (see `VectorFeature.units`); empty when not given.
    goal_units: tuple[str, ...] = ()
    #: What the goal vector is, for the dataset card.
    goal_description: str = "the hidden goal or style parameters"

    def goal_feature(self) -> VectorFeature:
        """The `goal` vector's names, units (`"?"` when `goal_units` is not given) and description."""
        units = self.goal_units or ("?",) * len(self.goal_names)
        return VectorFeature(self.goal_description, tuple(self.goal_names), tuple(units))

    @abc.abstractmethod
    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        """Plan one episode from the env's first observation and return what it will demonstrate."""

    @abc.abstractmethod
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Return the demonstrated action for the current observation."""

    def step_spec(self) -> EpisodeSpec | None:
        """Task and goal of the step that `act` just demonstrated, when they differ from the episode's
        `EpisodeSpec` (e.g. after a reversal); `None` (the default) keeps the episode's."""
        return None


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
    """

    episode_length: int = 100
    num_episodes: int = 100
    render_mode: str | None = "rgb_array"
    operator: OperatorConfig = field(default_factory=default_operator_config)
    operator_axes: int = 1
    num_modes: int = 1
    participant: int | None = None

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
            "operator_axes": self.operator_axes,
            "num_modes": self.num_modes,
            "participant": self.participant,
        }

    @property
    @abc.abstractmethod
    def robot_type(self) -> str:
        """LeRobot's `robot_type` written into recorded datasets."""

    @abc.abstractmethod
    def make_demonstrator(self) -> Demonstrator:
        """The scripted demonstrator that records this task."""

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
