"""What a simulated operator sees and what it does, shared by every task and every interface.

A task describes itself to the operator in *task space* (`OperatorView`): the point the person watches
(the fork tip, the planar end effector, ...) and where they want it to go, from the episode's hidden
goal. The operator answers with the input of a joystick and its buttons (`OperatorInput`); the env
wrapper carries it to the policy (`lerobot_latent.foundations.operator_input`).
"""

from __future__ import annotations

import abc
import importlib
import importlib.util
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import draccus
import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class OperatorView:
    """What the person sees at one step, in task space.

    Attributes:
        position: The controlled point (or pose coordinates) the person watches, shape `(k,)`.
        target: Where the person wants `position` to be now (their current sub-goal), shape `(k,)`.
        tolerance: Distance to `target` within which the person considers the sub-goal reached.
        final: Whether `target` is the last sub-goal (reaching it is when the person presses done).
        effect: Optional oracle of the interface's one-step effect at the current state:
            `effect(latents, mode)` maps stick inputs `(n, axes)` in interface mode `mode` to the motion
            of `position` they would cause this step, `(n, k)`. Only the `expert` operator (the control
            that knows the interface exactly) reads it; whoever has both the env and the interface (the
            study) supplies it. Other operators ignore it and learn the effect from experience.
        gripper: The gripper state the person wants at this sub-goal: +1 closed, -1 open, `None` for
            no wish (the gripper button is then left alone).
    """

    position: np.ndarray
    target: np.ndarray
    tolerance: float
    final: bool = True
    effect: Callable[[np.ndarray, int], np.ndarray] | None = None
    gripper: float | None = None


@dataclass(frozen=True)
class OperatorInput:
    """One step of joystick input.

    Attributes:
        latent: Stick axes in `[-1, 1]`, shape `(axes,)`.
        buttons: `(gripper, mode, done)`, see `lerobot_latent.foundations.operator_input.BUTTONS`.
    """

    latent: np.ndarray
    buttons: np.ndarray


class Operator(abc.ABC):
    """A simulated person: one instance is one participant across all their episodes.

    What it learns about the interface persists across `reset`s (as a participant's familiarity does).
    """

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode (the robot is back at its start; the learned interface model is kept)."""

    @abc.abstractmethod
    def act(self, view: OperatorView) -> OperatorInput:
        """The input for the next step, having watched the result of the previous one."""


@dataclass
class OperatorConfig(draccus.ChoiceRegistry, abc.ABC):
    """`--env.operator.type=...`: which simulated operator an env carries (registered by name)."""

    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)

    @classmethod
    def default_choice_name(cls) -> str:
        """Without `--env.operator.type`: the noisy-rational operator (`configuration_rational`)."""
        return "rational"

    @abc.abstractmethod
    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> Operator | None:
        """The operator of one participant (`seed`) for a stick of `axes` axes and an interface with
        `num_modes` modes; `None` for no operator. `step_s` is the env's step period in seconds (1/fps):
        operators that model time (a reaction delay) need it."""


@OperatorConfig.register_subclass("none")
@dataclass
class NoOperatorConfig(OperatorConfig):
    """No operator: for policies that need no joystick input (e.g. ACT)."""

    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> None:
        return None


class TaskView(abc.ABC):
    """How a person sees one task: the episode's goal, the task-space view and the success check."""

    @abc.abstractmethod
    def reset(self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
        """Choose (planar) or read (robosuite) the episode's goal, once the env has been reset."""

    @abc.abstractmethod
    def observe(self, env: gym.Env, observation: dict[str, Any], info: dict[str, Any]) -> OperatorView:
        """What the person sees now."""

    @abc.abstractmethod
    def end_effector(self, env: gym.Env) -> np.ndarray:
        """The point whose path is the trajectory (planar end effector, box center, fork tip, lip)."""

    def position(self, env: gym.Env) -> np.ndarray:
        """`OperatorView.position` in the env's current state (default: the end effector); the expert's
        oracle reads it with the arm moved by a candidate action."""
        return self.end_effector(env)

    def success(self, view: OperatorView, info: dict[str, Any]) -> bool:
        """Whether the episode counts as a success now (default: the task's own check)."""
        return bool(info["is_success"])

    def authority_goals(
        self, env: gym.Env, info: dict[str, Any], rng: np.random.Generator, count: int
    ) -> dict[str, TaskView] | None:
        """The task's goals for goal-ward authority (`lerobot-latent-authority`), once the env is reset
        (asked of a fresh view, not itself reset).

        By name, one view per goal, made from this view's own sub-goals: its `observe` gives that goal's
        target and tolerance at whatever state the arm is put in (it never moves on to another sub-goal),
        and every goal view watches the same `position` as this one. `count` is how many goals to draw
        where the task draws its goal at random. `None` (this default): the task declares no goals, and
        the measure refuses it."""
        return None


#: The gymnasium id of `make_task_env` (registered by `lerobot_latent.tasks`).
TASK_ENV_ID = "lerobot_latent/Task-v0"
#: The operator type of every task config unless `--env.operator.type` says otherwise, and its module.
DEFAULT_OPERATOR = "rational"
DEFAULT_OPERATOR_MODULE = "lerobot_latent.operators.rational"


def default_operator_config() -> OperatorConfig:
    """The default operator's config (`DEFAULT_OPERATOR`), looked up by name in the registry.

    If its module does not exist (a checkout without the simulated operators) there is no operator, and a
    warning says so; if the module exists but registers no such type, that is an error.
    """
    if DEFAULT_OPERATOR not in OperatorConfig.get_known_choices():
        if importlib.util.find_spec(DEFAULT_OPERATOR_MODULE) is None:
            logging.warning(
                f"{DEFAULT_OPERATOR_MODULE} is not installed: task envs carry no operator by default "
                "(pass --env.operator.type=... to choose one)."
            )
            return NoOperatorConfig()
        importlib.import_module(DEFAULT_OPERATOR_MODULE)
    if DEFAULT_OPERATOR not in OperatorConfig.get_known_choices():
        raise ValueError(
            f"{DEFAULT_OPERATOR_MODULE} registers no operator type {DEFAULT_OPERATOR!r}; known types: "
            f"{sorted(OperatorConfig.get_known_choices())}."
        )
    return OperatorConfig.get_choice_class(DEFAULT_OPERATOR)()
