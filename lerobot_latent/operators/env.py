"""The operator inside the environment: a gymnasium wrapper that adds a simulated person to any task.

`make_task_env` is the one gymnasium entry point of every `--env.type` (`TASK_ENV_ID`): LeRobot's
`make_env` calls `gym.make(cfg.gym_id, **cfg.gym_kwargs)`, so the raw task's id, the time limit, the
render mode and the operator all arrive as keyword arguments. It makes the raw task (importing its
package, e.g. `robosuite_tasks`, only then) and wraps it in `OperatorEnv` when an operator is asked for.

Every step of an `OperatorEnv`:

1. the task's view (its config's `make_view`) turns the new state into an `OperatorView`;
2. the operator answers with its joystick input, which is placed into the observation
   (`operator_observation`: `robot_state` for LeRobot 0.4.4, top-level `latent`/`buttons` for >= 0.5);
3. a press of "done" ends the episode (`terminated=True`); `info["is_success"]` is the task's check at
   that moment (planar tasks: the operator's goal reached within its tolerance).

An operator that reads the interface's exact effect (`--env.operator.type=expert`) gets it from an
`oracle.InterfaceOracle`: a shadow copy of the interface checkpoint `--env.operator.interface`, fed the
same observations as the evaluated policy (step 2's observation, after the operator has answered).

`info` also carries, every step, what an analysis needs: `goal` (the episode's hidden goal; for planar
tasks the one chosen here), `operator_latent`, `operator_buttons`, `operator_target` (the current
sub-goal), `end_effector` (the point whose path is the trajectory) and `participant`. `episodes` keeps
one `EpisodeRecord` per episode, including the auto-reset ones that lerobot-eval discards (their `seed`
is `None`).

One wrapper instance is one participant: its operator persists across resets, so what it learns carries
over from episode to episode (in lerobot-eval, sub-env i is the same instance in every batch). The
participant's seed is the `participant` argument, or else the seed of the first `reset(seed=...)`
(0 if the first reset is unseeded). Each seeded reset reseeds the episode's goal from that seed alone (the
same trial seed gives the same goal to every participant and interface) and the operator's noise from
(participant, seed); unseeded resets continue both generators.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.configs.policies import PreTrainedConfig

from lerobot_latent.foundations.checkpoint_files import refuse_unsafe_processors
from lerobot_latent.foundations.operator_contract import (
    NoOperatorConfig,
    Operator,
    OperatorConfig,
    OperatorInput,
    TaskView,
)
from lerobot_latent.foundations.operator_input import BUTTONS, CARRIER, DONE, operator_observation
from lerobot_latent.operators.oracle import InterfaceOracle
from lerobot_latent.policies.latent_action import LatentActionPolicy
from lerobot_latent.policies.latent_action.guard import Guard

#: Types of the task's `info` entries an `EpisodeRecord` keeps as its `metrics`.
SCALARS = (bool, int, float, np.bool_, np.integer, np.floating)


def make_task_env(
    task_id: str,
    operator: OperatorConfig | None = None,
    view: Callable[[], TaskView] | None = None,
    operator_axes: int = 1,
    num_modes: int = 1,
    participant: int | None = None,
    render_mode: str | None = None,
    guard: str | None = None,
    **task_kwargs: Any,
) -> gym.Env:
    """The raw task `task_id`, wrapped with an operator unless `operator` is `None` (or type `none`).

    Args:
        task_id: Gymnasium id of the raw task; its namespace is imported if it is not registered yet.
        operator: The operator's config.
        view: Makes what the operator sees of the task (the task config's `make_view`).
        operator_axes: Axes of the operator's stick.
        num_modes: Modes of the interface (the mode button cycles them).
        participant: Seed of the participant (see the module docstring).
        render_mode: "rgb_array" or `None`, forwarded to the task.
        guard: A guarded latent_action checkpoint whose α `info["guard_alpha"]` reports (operator envs).
        **task_kwargs: The task's own arguments.
    """
    if task_id not in gym.registry:
        importlib.import_module(task_id.split("/")[0])
    env = gym.make(task_id, render_mode=render_mode, disable_env_checker=True, **task_kwargs)
    if operator is None or isinstance(operator, NoOperatorConfig):
        return env
    return OperatorEnv(
        env,
        operator,
        view=view,
        axes=operator_axes,
        num_modes=num_modes,
        participant=participant,
        guard=guard,
    )


def shadow_guard(path: str | Path) -> Guard:
    """The guard of the latent_action checkpoint at `path`, loaded with the project's safe checks."""
    folder = Path(path)
    config = PreTrainedConfig.from_pretrained(folder) if (folder / "config.json").is_file() else None
    if config is None or config.type != "latent_action" or config.guard == "off":
        raise ValueError(
            f"--env.guard={path}: not a latent_action checkpoint with a guard; pass the --policy.path of a "
            "policy trained with --policy.guard=end_effector|return, or leave --env.guard unset."
        )
    refuse_unsafe_processors(folder)
    return LatentActionPolicy.from_pretrained(folder).guard_runtime()


@dataclass
class EpisodeRecord:
    """One episode of one participant, step by step (index 0 is the input given at reset).

    Attributes:
        participant: The participant's seed.
        seed: The reset seed (`None` for an auto-reset that lerobot-eval does not count).
        goal: The episode's hidden goal.
        latent: Stick input per observation, `(T + 1, axes)` once stacked.
        buttons: Buttons per observation, `(T + 1, 3)`.
        end_effector: End-effector position per observation, `(T + 1, k)`.
        robot_state: The robot's state per observation (`agent_pos`: what the policy is conditioned on),
            `(T + 1, d)`; empty for tasks whose observation has no `agent_pos`.
        environment_state: The task's `environment_state` per observation, `(T + 1, e)`; empty for tasks
            without one.
        actions: The action the task was given at each step, `(T, action_dim)`: with `robot_state` and
            `environment_state`, the trial as a demonstration (`studies.harmonic`).
        task: The task's instruction at the reset (`info["task"]`; empty if it gives none).
        success: `info["is_success"]` per observation.
        done_pressed: Whether the episode ended by the done button.
        metrics: The task's own scalar `info` entries at the latest observation (e.g. Grasp's
            `achieved_style` and `style_error`, `lift`).
        metrics_max: The largest value of each of those entries over the episode (a bool: whether it
            was ever true), so how far a trial got is known even when it ends in a timeout.
        metrics_min: The smallest value of each over the episode.
        guard_alpha: With a guard (`guard=`), α per observation: the latent action's share of the
            command the policy gives at that observation.
    """

    participant: int
    seed: int | None
    goal: np.ndarray
    latent: list[np.ndarray] = field(default_factory=list)
    buttons: list[np.ndarray] = field(default_factory=list)
    end_effector: list[np.ndarray] = field(default_factory=list)
    robot_state: list[np.ndarray] = field(default_factory=list)
    environment_state: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    task: str = ""
    success: list[bool] = field(default_factory=list)
    done_pressed: bool = False
    metrics: dict[str, float] = field(default_factory=dict)
    metrics_max: dict[str, float] = field(default_factory=dict)
    metrics_min: dict[str, float] = field(default_factory=dict)
    guard_alpha: list[float] = field(default_factory=list)

    @property
    def steps(self) -> int:
        """Environment steps taken."""
        return len(self.latent) - 1

    def joystick_input(self, dt: float) -> float:
        """Integrated stick magnitude over the steps the policy acted on, `Σ ‖z_t‖ dt`."""
        return float(sum(np.linalg.norm(z) for z in self.latent[:-1]) * dt)

    def trajectory_length(self) -> float:
        """Length of the end effector's path."""
        points = np.asarray(self.end_effector)
        return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


class OperatorEnv(gym.Wrapper):
    """Adds an operator with a hidden goal to a task env (see the module docstring).

    Args:
        env: The raw task env (planar or robosuite).
        operator: The operator's config; `make(axes, num_modes, participant)` builds the participant.
        view: Makes the task's view (`LatentTaskConfig.make_view`): what the operator sees.
        axes: Axes of the stick.
        num_modes: Modes of the interface.
        participant: Seed of the participant; `None` takes the first reset's seed.
        guard: A guarded latent_action checkpoint: its α goes into `info["guard_alpha"]` (a shadow
            copy of its guard, fed the observed states as the evaluated policy is).
    """

    def __init__(
        self,
        env: gym.Env,
        operator: OperatorConfig,
        view: Callable[[], TaskView] | None,
        axes: int = 1,
        num_modes: int = 1,
        participant: int | None = None,
        guard: str | None = None,
    ):
        super().__init__(env)
        if axes < 1 or num_modes < 1:
            raise ValueError(f"axes and num_modes must be positive, got {axes} and {num_modes}.")
        self.operator_config = operator
        self.axes = axes
        self.num_modes = num_modes
        if view is None:
            raise ValueError(
                f"No operator view for task {type(env.unwrapped).__name__}: its task config must name one "
                "(LatentTaskConfig.make_view), or evaluate without an operator (--env.operator.type=none)."
            )
        self.view = view()
        #: The expert's oracle (`OperatorView.effect`), for operators that read it.
        self.oracle = (
            InterfaceOracle(operator.interface, env.unwrapped, self.view)
            if getattr(operator, "expert", False)
            else None
        )
        #: The shadow of the evaluated policy's guard (`guard=`), whose α goes into `info`.
        self.guard = None if guard is None else shadow_guard(guard)
        self.participant = participant
        self.operator: Operator | None = None
        self.episodes: list[EpisodeRecord] = []
        self._goal_rng: np.random.Generator | None = None
        self._operator_rng: np.random.Generator | None = None
        self._goal = np.zeros(0, dtype=np.float32)
        self._done_pending = False
        latent = gym.spaces.Box(-1.0, 1.0, shape=(axes,), dtype=np.float32)
        buttons = gym.spaces.Box(-1.0, 1.0, shape=(len(BUTTONS),), dtype=np.float32)
        self.observation_space = gym.spaces.Dict(
            {
                **env.observation_space.spaces,
                CARRIER: gym.spaces.Dict({"latent": latent, "buttons": buttons}),
                "latent": latent,
                "buttons": buttons,
            }
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        if self.participant is None:
            self.participant = 0 if seed is None else int(seed)
        if self.operator is None:  # (a study may have set the participant's operator of an earlier task)
            self.operator = self.operator_config.make(
                self.axes, self.num_modes, self.participant, step_s=self.env.unwrapped.dt
            )
            if self.operator is None:
                raise ValueError(f"Operator type {self.operator_config.type!r} made no operator.")
        if seed is not None or self._goal_rng is None:
            seed_value = 0 if seed is None else int(seed)
            self._goal_rng = np.random.default_rng(seed_value)
            self._operator_rng = np.random.default_rng([self.participant, seed_value])
        self._goal = self.view.reset(self.env.unwrapped, info, self._goal_rng)
        self.operator.reset(self._operator_rng)
        if self.oracle is not None:
            self.oracle.reset()
        if self.guard is not None:
            self.guard.reset()
        self.episodes.append(
            EpisodeRecord(
                participant=self.participant, seed=seed, goal=self._goal, task=str(info.get("task", ""))
            )
        )
        observation, info, done = self._operate(observation, info)
        self._done_pending = done
        return observation, info

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        self.episodes[-1].actions.append(np.array(action, dtype=np.float32))
        observation, reward, terminated, truncated, info = self.env.step(action)
        observation, info, done = self._operate(observation, info)
        done, self._done_pending = done or self._done_pending, False
        self.episodes[-1].done_pressed = done
        return observation, reward, terminated or done, truncated, info

    def _operate(self, observation: dict[str, Any], info: dict[str, Any]) -> tuple[dict, dict, bool]:
        """The operator watches the new state and answers; the answer goes into the observation."""
        unwrapped = self.env.unwrapped
        view = self.view.observe(unwrapped, observation, info)
        if self.oracle is not None:
            view = dataclasses.replace(view, effect=functools.partial(self.oracle.effect, observation))
        command = self._validated(self.operator.act(view))
        metrics = {key: float(value) for key, value in info.items() if isinstance(value, SCALARS)}
        end_effector = np.asarray(self.view.end_effector(unwrapped), dtype=np.float32)
        info = {
            **info,
            "is_success": self.view.success(view, info),
            "goal": self._goal,
            "operator_latent": command.latent,
            "operator_buttons": command.buttons,
            "operator_target": np.asarray(view.target, dtype=np.float32),
            "end_effector": end_effector,
            "participant": self.participant,
        }
        record = self.episodes[-1]
        if self.guard is not None:
            state = np.asarray(observation["agent_pos"], dtype=np.float64)[None]
            info["guard_alpha"] = float(self.guard.update_alpha(state, np.isfinite(state).all(1))[0])
            record.guard_alpha.append(info["guard_alpha"])
        record.latent.append(command.latent)
        record.buttons.append(command.buttons)
        record.end_effector.append(end_effector)
        if "agent_pos" in observation:
            record.robot_state.append(np.array(observation["agent_pos"], dtype=np.float32))
        if "environment_state" in observation:
            record.environment_state.append(np.array(observation["environment_state"], dtype=np.float32))
        record.success.append(info["is_success"])
        record.metrics = metrics
        for key, value in metrics.items():
            record.metrics_max[key] = max(value, record.metrics_max.get(key, value))
            record.metrics_min[key] = min(value, record.metrics_min.get(key, value))
        observation = {**observation, **operator_observation(command.latent, command.buttons)}
        if self.oracle is not None:
            self.oracle.observe(observation)
        return observation, info, bool(command.buttons[DONE] > 0.5)

    def _validated(self, command: OperatorInput) -> OperatorInput:
        latent = np.asarray(command.latent, dtype=np.float32)
        buttons = np.asarray(command.buttons, dtype=np.float32)
        name = type(self.operator).__name__
        if latent.shape != (self.axes,) or buttons.shape != (len(BUTTONS),):
            raise ValueError(
                f"{name} must return a latent of shape ({self.axes},) and buttons of shape "
                f"({len(BUTTONS)},) {BUTTONS}, got {latent.shape} and {buttons.shape}."
            )
        if not (np.all(np.isfinite(latent)) and np.all(np.isfinite(buttons))):
            raise ValueError(f"{name} returned a non-finite input: latent {latent}, buttons {buttons}.")
        # np.minimum/np.maximum: np.clip's result at a fraction of its call cost.
        return OperatorInput(
            latent=np.minimum(np.maximum(latent, -1.0), 1.0),
            buttons=np.minimum(np.maximum(buttons, -1.0), 1.0),
        )
