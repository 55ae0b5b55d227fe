"""What every task provides, whatever its simulator: the meaning of its vectors, and its demonstrator.

A task's env names the entries of its observation vectors and action (`VectorFeature`, LeRobot's `names`
and the dataset card's units); its scripted demonstrator (`Demonstrator`) records episodes, each with the
task string and hidden goal of an `EpisodeSpec`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np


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
