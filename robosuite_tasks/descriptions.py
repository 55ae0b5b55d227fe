"""How a robosuite task describes itself, in plain terms: what each entry of its vectors is, and the
base class of its scripted demonstrators.

This package knows nothing of LeRobot or lerobot-latent; `lerobot_latent.tasks.robosuite` adapts these
descriptions to LeRobot features and its demonstrator contract.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class VectorLayout:
    """What each entry of one vector (an observation part or the action) holds.

    Attributes:
        description: What the vector is, in a few words (e.g. "arm joint positions").
        entries: `(name, unit)` of each entry, in order (`("panda_joint1", "rad")`; unit `"1"` for a pure
            number or a ±1 code).
    """

    description: str
    entries: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, description: str, names: tuple[str, ...] | list[str], unit: str) -> VectorLayout:
        """Entries that all share one unit."""
        return cls(description, tuple((name, unit) for name in names))

    @classmethod
    def from_names(cls, description: str, names: tuple[str, ...], units: tuple[str, ...]) -> VectorLayout:
        """Entries from parallel tuples of names and units."""
        if len(names) != len(units):
            raise ValueError(f"{len(names)} names but {len(units)} units: {names}, {units}.")
        return cls(description, tuple(zip(names, units, strict=True)))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.entries)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(unit for _, unit in self.entries)

    def __add__(self, other: VectorLayout) -> VectorLayout:
        """The concatenation of two vectors (descriptions joined by "and")."""
        return VectorLayout(f"{self.description} and {other.description}", self.entries + other.entries)


class Demonstration(NamedTuple):
    """What a demonstrator will show in one episode: the task string and the hidden goal vector."""

    task: str
    goal: np.ndarray


class TaskDemonstrator(abc.ABC):
    """A scripted expert of one robosuite task class (`task_class`); one instance records many episodes.

    `reset` binds the demonstrator to the gymnasium env's task (`self.env`, its control period `self.dt`,
    refusing another task), lets the subclass plan the episode (`plan_episode`) and returns the episode's
    `Demonstration`, read from the task's `info`. Then `act(observation)` gives each step's action. The goal
    vector's names, units and description are the task's (`task_class.goal_names`, ...).
    """

    #: The robosuite task this demonstrator drives.
    task_class: type

    @property
    def goal_names(self) -> tuple[str, ...]:
        return self.task_class.goal_names

    @property
    def goal_units(self) -> tuple[str, ...]:
        return self.task_class.goal_units

    @property
    def goal_description(self) -> str:
        return self.task_class.goal_description

    def reset(
        self, env: gym.Env, observation: dict[str, np.ndarray], info: dict[str, Any], rng: np.random.Generator
    ) -> Demonstration:
        """Bind to `env`'s task, plan one episode from its first observation, and say what it shows."""
        task_env = env.unwrapped.task_env
        if not isinstance(task_env, self.task_class):
            raise TypeError(
                f"{type(self).__name__} drives {self.task_class.__name__}, got {type(task_env).__name__}."
            )
        self.env, self.dt = task_env, task_env.control_timestep
        self.plan_episode(rng)
        return Demonstration(task=info["task"], goal=np.asarray(info["goal"], dtype=np.float32))

    @abc.abstractmethod
    def plan_episode(self, rng: np.random.Generator) -> None:
        """Plan the episode from the task's current state (`self.env`)."""

    @abc.abstractmethod
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The demonstrated action for the current observation."""

    def step_spec(self) -> Demonstration | None:
        """What the step just acted demonstrates, when it differs from the episode's (`None`: the same)."""
        return None
