"""A `robosuite_tasks` demonstrator behind lerobot-latent's `Demonstrator` contract.

`robosuite_tasks` plans and acts in its own terms (`TaskDemonstrator`, `Demonstration`); the recorder
reads an `EpisodeSpec` and the goal's `VectorFeature`. This adapter is the only place they meet.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lerobot_latent.foundations.task_contract import Demonstrator, EpisodeSpec


class ScriptedDemonstrator(Demonstrator):
    """Wraps one `robosuite_tasks.descriptions.TaskDemonstrator` (`scripted`)."""

    def __init__(self, scripted: Any):
        self.scripted = scripted
        self.goal_names = tuple(scripted.goal_names)
        self.goal_units = tuple(scripted.goal_units)
        self.goal_description = scripted.goal_description

    def __getattr__(self, name: str) -> Any:
        """The wrapped demonstrator's own state (its plan, phase, tilt, ...) reads through the adapter."""
        if name == "scripted":  # (not set yet: during unpickling)
            raise AttributeError(name)
        return getattr(self.scripted, name)

    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> EpisodeSpec:
        return EpisodeSpec(*self.scripted.reset(env, observation, info, rng))

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return self.scripted.act(observation)

    def step_spec(self) -> EpisodeSpec | None:
        spec = self.scripted.step_spec()
        return None if spec is None else EpisodeSpec(*spec)
