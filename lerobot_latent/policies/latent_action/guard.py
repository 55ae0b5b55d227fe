"""The guard: latent actions that hand control back when the robot leaves the demonstrated states.

Losey et al. (§VII): "once the robot reached configurations where we had not provided demonstrations the
latent actions became erratic … robots should not always rely on latent actions". With
`--policy.guard=end_effector|return` the checkpoint stores a familiarity model of the training states
(`policies.familiarity`, the studies' coverage measure, calibrated on held-out episodes) and at every
control step:

    ν = novelty(s)                                   (1: as far as a typical held-out demonstration)
    α* = ramp(ν)                                     1 below `guard_ramp_start`·thr, 0 above
                                                     `guard_ramp_end`·thr, a smoothstep in between
    α  = follow(α_prev, α*)                          moves only when α* leaves α ± `guard_play`
                                                     (hysteresis; it settles on exactly 1 and 0), by
                                                     at most `guard_max_change` per step (rate limit)
    command = α·φ(z, s) + (1 − α)·fallback(z, buttons, s)     (action units, then the safety step)

Fallbacks: `end_effector`, the same stick driving the `end_effector` policy's mode-switching
teleoperation (its mode button, `observation.buttons[1]`), and `return`, motion toward the nearest
demonstrated state scaled by the stick's magnitude. `Guard` is the run-time part, in NumPy, shared by
`select_action` and `LatentController.step`, so both paths give the same command. The fallback is "in
control" while α < 0.5 (`in_control`).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_latent.foundations.operator_input import BUTTONS, OBS_BUTTONS
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.policies.end_effector.modeling_end_effector import EndEffectorPolicy
from lerobot_latent.policies.familiarity import Familiarity, FamiliarityParts, calibrate, parts_problems
from lerobot_latent.policies.latent_action.configuration_latent_action import LatentActionConfig
from lerobot_latent.policies.latent_action.processor_latent_action import (
    action_limits,
    normalization_affines,
)

#: α below this: the fallback is in control (what teleop prints and the studies count).
IN_CONTROL = 0.5
#: The familiarity model's buffers (float64) and the unit maps the fallbacks need, in checkpoint order.
PART_BUFFERS = ("states", "mean", "std", "scale", "threshold")
UNIT_BUFFERS = ("state_scale", "state_offset", "action_scale", "action_offset", "action_low", "action_high")


def ramp(novelty: float, threshold: float, start: float, end: float) -> float:
    """α* of a novelty: 1 up to `start`·threshold, 0 from `end`·threshold, a smoothstep between."""
    t = min(max((novelty / threshold - start) / (end - start), 0.0), 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


def follow(previous: float, target: float, play: float, max_change: float) -> float:
    """The new α: `previous` moved just into `target ± play` (exactly onto 1 or 0 when the target is
    there), by at most `max_change` (module docstring)."""
    low = 1.0 if target >= 1.0 else target - play
    high = 0.0 if target <= 0.0 else target + play
    change = min(max(previous, low), high) - previous
    return min(max(previous + min(max(change, -max_change), max_change), 0.0), 1.0)


class GuardModel(nn.Module):
    """The guard's checkpoint tensors (float64 buffers, saved in `model.safetensors` as `guard_model.*`).

    The familiarity model (`FamiliarityParts`: `config.guard_states` training states, their mean and
    std, the held-out scale and threshold) and the unit maps of the fallbacks: the state normalization
    and the action normalization (`normalized = scale·x + offset`) and the action limits.
    """

    def __init__(self, config: LatentActionConfig):
        super().__init__()
        d, a = config.input_features[OBS_STATE].shape[0], config.action_dim
        shapes = {"states": (config.guard_states, d), "mean": (d,), "std": (d,), "scale": (), "threshold": ()}
        shapes |= {"state_scale": (d,), "state_offset": (d,), "action_scale": (a,), "action_offset": (a,)}
        shapes |= {"action_low": (a,), "action_high": (a,)}
        for name, shape in shapes.items():
            self.register_buffer(name, torch.ones(shape, dtype=torch.float64))

    def set_parts(self, parts: FamiliarityParts) -> None:
        """Store a fitted familiarity model (the number of states may change)."""
        values = {name: getattr(parts, name) for name in PART_BUFFERS}
        for name, value in values.items():
            self.register_buffer(name, torch.as_tensor(np.asarray(value, dtype=np.float64)).clone())

    def set_units(self, config: LatentActionConfig, dataset_stats: dict) -> None:
        """Store the state and action normalizations and the action limits of `dataset_stats`."""
        affines = normalization_affines(config, dataset_stats, (OBS_STATE,))
        state, action = affines[OBS_STATE], affines[ACTION]
        low, high = action_limits(config, dataset_stats)
        values = [*state, *action, torch.tensor(low), torch.tensor(high)]
        for name, value in zip(UNIT_BUFFERS, values, strict=True):
            getattr(self, name).copy_(value.double())

    def parts(self, k: int) -> FamiliarityParts:
        arrays = {name: getattr(self, name).detach().cpu().numpy() for name in PART_BUFFERS}
        return FamiliarityParts(
            arrays["states"],
            arrays["mean"],
            arrays["std"],
            float(arrays["scale"]),
            float(arrays["threshold"]),
            k,
        )

    def units(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name).detach().cpu().numpy().copy() for name in UNIT_BUFFERS}


def guard_problems(model: GuardModel, config: LatentActionConfig) -> list[str]:
    """Why a checkpoint's guard cannot run (empty: it can): an unfitted or malformed familiarity model,
    unit maps or limits."""
    if config.guard_states < 1:
        return [
            "guard_states: 0, the guard was never fitted; train with --policy.guard=... (the trainer fits "
            "it on the training states) or set --policy.guard=off"
        ]
    problems = [f"guard_model: {problem}" for problem in parts_problems(model.parts(config.guard_k))]
    units = model.units()
    if not all(np.all(np.isfinite(value)) for value in units.values()):
        problems.append("guard_model: non-finite unit maps or action limits")
    elif np.any(units["state_scale"] == 0) or np.any(units["action_scale"] == 0):
        problems.append(
            "guard_model.state_scale/action_scale: zero scale (the normalization is not invertible)"
        )
    elif np.any(units["action_low"] > units["action_high"]):
        problems.append("guard_model.action_low/action_high: action_low exceeds action_high")
    return problems


def dataset_states(root: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Every finite `observation.state` row of the LeRobotDataset at `root`, with its episode index."""
    files = sorted(Path(root).glob("data/*/*.parquet"))
    if not files:
        raise ValueError(f"--policy.guard: no data files under {root}/data to fit the familiarity model on.")
    tables = [pq.read_table(file, columns=[OBS_STATE, "episode_index"]) for file in files]
    states = np.concatenate([np.stack(t.column(OBS_STATE).to_numpy(zero_copy_only=False)) for t in tables])
    episodes = np.concatenate([t.column("episode_index").to_numpy() for t in tables])
    finite = np.isfinite(states).all(axis=1)
    return states[finite].astype(np.float64), episodes[finite]


def fit_familiarity(config: LatentActionConfig, states: np.ndarray, episodes: np.ndarray) -> FamiliarityParts:
    """The familiarity model of training states (every `stride`-th frame, at most `guard_max_states`)."""
    states, episodes = np.asarray(states, dtype=np.float64), np.asarray(episodes)
    stride = max(1, -(-len(states) // config.guard_max_states))
    return calibrate(
        states[::stride], episodes[::stride], config.guard_k, config.guard_folds, config.guard_quantile
    )


class EndEffectorFallback:
    """The stick drives the `end_effector` policy (its mapping, modes and mode button)."""

    #: The command does not use the nearest training state.
    needs_nearest = False

    def __init__(self, config: LatentActionConfig):
        d = config.input_features[OBS_STATE].shape[0]
        ee = EndEffectorConfig(
            robot=config.guard_robot,
            modes=config.guard_modes,
            linear_speed=config.guard_linear_speed,
            angular_speed=config.guard_angular_speed,
            input_features={OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(d,))},
            output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(config.action_dim,))},
        )
        if ee.axes != config.latent_dim:
            raise ValueError(
                f"--policy.guard=end_effector: its modes {ee.modes} take {ee.axes} stick axes, the latent "
                f"{config.latent_dim}; set --policy.guard_modes with {config.latent_dim} entries per mode."
            )
        try:
            self.policy = EndEffectorPolicy(ee)
        except ValueError as error:
            raise ValueError(f"--policy.guard=end_effector: {error}") from None
        self.latent_range = config.latent_range

    def command(self, stick, buttons, state, nearest, rows) -> np.ndarray:
        """The end_effector policy's actions (action units) for the `rows` (the others: zero, and their
        mode state unchanged)."""
        inputs = {"stick": stick / self.latent_range, "buttons": buttons, "state": state}
        return self.policy.joint_actions(inputs, rows)

    def command_one(self, stick, buttons, state, nearest) -> np.ndarray:
        """`command` of one row that runs (the end_effector policy's `joint_action_one`)."""
        return self.policy.joint_action_one(stick / self.latent_range, buttons, state)

    def reset(self) -> None:
        self.policy.reset()

    def branch(self, rows: int, mode: int | None) -> EndEffectorFallback:
        branch = copy.copy(self)
        branch.policy = self.policy.branch(rows, mode)
        return branch


class ReturnFallback:
    """Toward the nearest demonstrated state: on each velocity entry (the task's declaration),
    ‖stick‖/range · (nearest − s) / `guard_return_s`, scaled down uniformly into the action limits."""

    #: The command moves toward the nearest training state.
    needs_nearest = True

    def __init__(self, config: LatentActionConfig, units: dict[str, np.ndarray]):
        velocity_of = config.action_velocity_of(
            config.guard_task or config.relabel_task, "guard_task", "guard"
        )
        d = config.input_features[OBS_STATE].shape[0]
        if len(velocity_of) != config.action_dim or any(
            i is not None and not 0 <= i < d for i in velocity_of
        ):
            raise ValueError(
                f"--policy.guard_task declares velocities {velocity_of} for {config.action_dim} action and "
                f"{d} state entries; set the task the dataset was recorded with."
            )
        self.action_entries = np.array([k for k, i in enumerate(velocity_of) if i is not None])
        self.state_entries = np.array([i for i in velocity_of if i is not None])
        self.latent_range, self.seconds = config.latent_range, config.guard_return_s
        self.low, self.high = units["action_low"], units["action_high"]
        # `command_one`'s limits of the velocity entries (a limit of the wrong sign never binds).
        high, low = self.high[self.action_entries], self.low[self.action_entries]
        self._high, self._low = np.where(high > 0, high, np.inf), np.where(low < 0, low, -np.inf)

    def command(self, stick, buttons, state, nearest, rows) -> np.ndarray:
        """The motion toward `nearest` (action units) for the `rows` (the others: zero)."""
        magnitude = (
            np.minimum(np.sqrt(np.einsum("bi,bi->b", stick, stick)), self.latent_range) / self.latent_range
        )
        action = np.zeros((len(stick), len(self.low)))
        velocity = (nearest - state)[:, self.state_entries] * (magnitude / self.seconds)[:, None]
        high, low = self.high[self.action_entries], self.low[self.action_entries]
        ratio = np.where(velocity > 0, velocity / np.where(high > 0, high, np.inf), 0.0)
        ratio = np.maximum(ratio, np.where(velocity < 0, velocity / np.where(low < 0, low, -np.inf), 0.0))
        action[:, self.action_entries] = velocity / np.maximum(1.0, ratio.max(axis=1, initial=0.0))[:, None]
        action[~rows] = 0.0
        return action

    def command_one(self, stick, buttons, state, nearest) -> np.ndarray:
        """`command` of one row that runs, on vectors."""
        magnitude = min(float(np.sqrt(stick.dot(stick))), self.latent_range) / self.latent_range
        velocity = (nearest[self.state_entries] - state[self.state_entries]) * (magnitude / self.seconds)
        ratio = max(
            float((velocity / self._high).max(initial=0.0)), float((velocity / self._low).max(initial=0.0))
        )
        action = np.zeros(len(self.low))
        action[self.action_entries] = velocity / max(1.0, ratio)
        return action

    def reset(self) -> None:
        """Stateless."""

    def branch(self, rows: int, mode: int | None) -> ReturnFallback:
        if mode not in (None, 0):
            raise ValueError(f"The return fallback has one mode (0), got mode {mode}.")
        return self


def make_fallback(config: LatentActionConfig, units: dict[str, np.ndarray]):
    """The fallback `config.guard` names (`units`: `GuardModel.units()`); a one-line error if it cannot
    be built for this policy."""
    return EndEffectorFallback(config) if config.guard == "end_effector" else ReturnFallback(config, units)


class Guard:
    """The guard at run time, for a batch of independent episodes (module docstring).

    Args:
        model: The checkpoint's `GuardModel`.
        config: The policy's config (the guard's settings).
    """

    def __init__(self, model: GuardModel, config: LatentActionConfig):
        problems = guard_problems(model, config)
        if problems:
            raise ValueError(f"The checkpoint's guard is unusable: {'; '.join(problems)}.")
        self.config = config
        self.familiarity = Familiarity(model.parts(config.guard_k))
        self.units = model.units()
        self.fallback = make_fallback(config, self.units)
        self.alpha: np.ndarray | None = None
        # `step_one` skips the search where the novelty bounds prove α* is exactly 1 (below the ramp)
        # or 0 (beyond it), with a margin far above the float rounding of `ramp`.
        self._threshold = self.familiarity.threshold
        self._ramp_start = config.guard_ramp_start * self._threshold * (1.0 - 1e-9)
        self._ramp_end = config.guard_ramp_end * self._threshold * (1.0 + 1e-9)
        self._no_buttons = np.zeros(len(BUTTONS))

    def reset(self) -> None:
        """New episodes: α starts at the first state's ramp, the fallback in its first mode."""
        self.alpha = None
        self.fallback.reset()

    def branch(self, rows: int, mode: int | None = None) -> Guard:
        """A copy whose state is row 0's, repeated `rows` times (this guard unchanged)."""
        branch = copy.copy(self)
        branch.alpha = None if self.alpha is None else np.repeat(self.alpha[:1], rows)
        branch.fallback = self.fallback.branch(rows, mode)
        return branch

    def update_alpha(self, state: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance α of the `valid` rows for states `(B, d)` (state units); return α `(B,)` and the
        nearest training state of each row. α depends on the states alone (a shadow fed the same
        states, as the env's `info["guard_alpha"]` is, has the policy's α)."""
        config = self.config
        first = self.alpha is None or len(self.alpha) != len(valid)
        if first:
            self.alpha = np.ones(len(valid))
        novelty, nearest = self.familiarity.nearest(state)
        threshold = self.familiarity.threshold
        for row in np.flatnonzero(valid):
            target = ramp(float(novelty[row]), threshold, config.guard_ramp_start, config.guard_ramp_end)
            previous = float(self.alpha[row])
            self.alpha[row] = (
                target if first else follow(previous, target, config.guard_play, config.guard_max_change)
            )
        return self.alpha.copy(), nearest

    def step_one(
        self, stick: np.ndarray, buttons: np.ndarray | None, state: np.ndarray, valid: bool
    ) -> tuple[float, np.ndarray | None]:
        """`step` for one episode (`LatentController.step`), without the batch's overhead: α and the
        fallback's command `(action_dim,)`, or `None` where the fallback has no share (α = 1 or an
        invalid input). `buttons`: the raw `(gripper, mode, done)` (non-finite entries read as not
        pressed), `None`: none pressed. The same α and commands as `step` with one row (a test)."""
        config = self.config
        if self.alpha is None or len(self.alpha) != 1:
            self.alpha, first = np.ones(1), True
        else:
            first = False
        if not valid:
            return float(self.alpha[0]), None
        familiarity, needs_nearest = self.familiarity, self.fallback.needs_nearest
        lower, upper, nearest = familiarity.bounds_one(state)
        if self._ramp_start < upper and lower < self._ramp_end:
            upper = min(upper, familiarity.upper_bound_one(state))
        if upper <= self._ramp_start:
            target = 1.0
        elif lower >= self._ramp_end:
            target = 0.0
        else:
            novelty, nearest = familiarity.nearest_one(state)
            target = ramp(novelty, self._threshold, config.guard_ramp_start, config.guard_ramp_end)
        alpha = (
            target
            if first
            else follow(float(self.alpha[0]), target, config.guard_play, config.guard_max_change)
        )
        if alpha < 1.0 and nearest is None and needs_nearest:
            nearest = familiarity.nearest_state_one(state)
        self.alpha[0] = alpha
        if alpha >= 1.0:
            return alpha, None
        # Non-finite buttons need no replacing: every comparison with NaN is false (not pressed).
        buttons = self._no_buttons if buttons is None else buttons
        return alpha, self.fallback.command_one(stick, buttons, state, nearest)

    def step(
        self, stick: np.ndarray, buttons: np.ndarray, state: np.ndarray, valid: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """α `(B,)` and the fallback's command `(B, action_dim)` (action units) for stick inputs, buttons
        and states (state units) of a batch; advances α of the valid rows. The fallback runs (and its
        mode button acts) only on rows where it has a share of the command (α < 1); elsewhere its
        command is zero and its state stays as it was."""
        alpha, nearest = self.update_alpha(state, valid)
        sharing = valid & (alpha < 1.0)
        if not sharing.any():
            return alpha, np.zeros((len(valid), len(self.units["action_low"])))
        return alpha, self.fallback.command(stick, buttons, state, nearest, sharing)


def in_control(alpha: float) -> str:
    """Who drives the arm at this α: `"latent"` or `"fallback"`."""
    return "fallback" if alpha < IN_CONTROL else "latent"


def guard_inputs(
    batch: dict, stick: Tensor, state: Tensor, model: GuardModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The guard's NumPy inputs on the `select_action` path: the stick, the buttons (none pressed if the
    batch has none) and the state in state units (the preprocessor normalized it)."""
    rows = len(stick)
    if OBS_BUTTONS in batch:
        buttons = batch[OBS_BUTTONS]
        buttons = buttons.detach().cpu().numpy() if isinstance(buttons, Tensor) else np.asarray(buttons)
        buttons = np.nan_to_num(buttons.astype(np.float64).reshape(rows, len(BUTTONS)))
    else:
        buttons = np.zeros((rows, len(BUTTONS)))
    raw = (state.detach().cpu().double() - model.state_offset) / model.state_scale
    return stick.detach().cpu().double().numpy(), buttons, raw.numpy()
