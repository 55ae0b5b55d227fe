"""The shared set-up of the planar tasks' scripted demonstrators."""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np

from lerobot_latent.foundations.task_contract import Demonstrator, EpisodeSpec
from lerobot_latent.tasks.planar.speed import SpeedProfile


class PlanarDemonstrator(Demonstrator):
    """A planar task's demonstrator: `reset` binds the unwrapped env (`self.env`), restarts the episode's
    clock (`self.t`), plans the episode (`plan_episode`) and returns the spec of its first step."""

    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        self.env = env.unwrapped
        self.t = 0.0
        self.plan_episode(rng)
        return self.step_spec()

    @abc.abstractmethod
    def plan_episode(self, rng: np.random.Generator) -> None:
        """Draw what this episode demonstrates."""

    @abc.abstractmethod
    def step_spec(self) -> EpisodeSpec:
        """Task and goal of the step just acted (of the episode's first step, right after `reset`)."""


class PacedDemonstrator(PlanarDemonstrator):
    """A planar demonstrator moving at a smoothly varying speed (`SpeedProfile`), drawn per episode after
    the motion's own choices (`plan_motion`).

    Args:
        speed_range: Range of the episode's mean speed.
        speed_variation: Relative amplitude of the slow speed oscillation within an episode.
    """

    def __init__(self, speed_range: tuple[float, float], speed_variation: float = 0.25):
        self.speed_range = speed_range
        self.speed_variation = speed_variation

    def plan_episode(self, rng: np.random.Generator) -> None:
        self.plan_motion(rng)
        self.speed = SpeedProfile.sample(rng, self.speed_range, self.speed_variation)

    @abc.abstractmethod
    def plan_motion(self, rng: np.random.Generator) -> None:
        """Draw the episode's direction or heading (before its speed)."""
