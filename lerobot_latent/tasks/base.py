"""What every lerobot-latent task provides: an EnvConfig for LeRobot's CLIs and a scripted demonstrator."""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.envs.configs import EnvConfig


@dataclass(frozen=True)
class EpisodeSpec:
    """What a demonstrator decided for one episode.

    Attributes:
        task: Natural-language task string stored with every frame (LeRobot's `task`).
        goal: The episode's hidden goal or style parameters, stored as the `goal` feature so that analysis
            never has to re-simulate. Never part of the policy's observation.
    """

    task: str
    goal: np.ndarray


class Demonstrator(abc.ABC):
    """A scripted expert: one instance records many episodes, one `reset` per episode."""

    #: Names of the entries of `EpisodeSpec.goal`, in order.
    goal_names: tuple[str, ...] = ()

    @abc.abstractmethod
    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        """Plan one episode from the env's first observation and return what it will demonstrate."""

    @abc.abstractmethod
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Return the demonstrated action for the current observation."""


@dataclass
class LatentTaskConfig(EnvConfig, abc.ABC):
    """Base EnvConfig of our tasks, so `lerobot-latent-record` and `lerobot-eval` share one description.

    Subclasses register themselves with `@EnvConfig.register_subclass("<name>")`, set `features` and
    `features_map` the LeRobot way, and name the gymnasium id they registered.

    Args:
        episode_length: Steps per episode, for recording and for `lerobot-eval` rollouts.
        num_episodes: Episodes a dataset holds by default (`--dataset.num_episodes` overrides it).
    """

    episode_length: int = 100
    num_episodes: int = 100

    @property
    @abc.abstractmethod
    def gym_id(self) -> str:
        """The id this task registered with gymnasium (LeRobot's `make_env` calls `gym.make` with it)."""

    @property
    def package_name(self) -> str:
        """Module that registers the gymnasium id (imported by LeRobot's `make_env` if needed)."""
        return "lerobot_latent.tasks"

    @property
    @abc.abstractmethod
    def robot_type(self) -> str:
        """LeRobot's `robot_type` written into recorded datasets."""

    @abc.abstractmethod
    def make_demonstrator(self) -> Demonstrator:
        """The scripted demonstrator that records this task."""

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """One (non-vectorized) instance of the task's environment."""
        kwargs = dict(self.gym_kwargs)
        if render_mode is not None:
            kwargs["render_mode"] = render_mode
        return gym.make(
            self.gym_id,
            max_episode_steps=self.episode_length,
            disable_env_checker=self.disable_env_checker,
            **kwargs,
        )
