"""The noisy-rational, goal-directed simulated operator (`--env.operator.type=rational`, the default)
and its expert control (`--env.operator.type=expert`); configured in `configuration_rational`.

Each step the operator chooses among candidate inputs — a grid of stick directions and magnitudes, zero,
the mode toggle (interfaces with several modes) — by Boltzmann-rational choice with rationality β (β =
∞: always the best-scoring input), scoring each by the progress toward its current sub-goal that its
*own* model of the interface predicts (the toggle: the best stick score plus what switching gains, see
`_switch_gain`). The score is scale-free: progress divided by the smaller of the largest step the person
believes the interface can make and the remaining distance, so the best conceivable input scores 1
whatever the task's units or the interface's speed, and β means the same on every task and interface. It
acts on what it saw a reaction time ago (compensating for the inputs it has issued since, with its
model, as a Smith predictor does), its stick lands with signal-dependent noise, and once it believes the
final target reached it rests the stick and presses done when it sees the point stay there. The gripper
button: when the gripper state the view wished a reaction time ago (`OperatorView.gripper`) differs from
the state the person believes the gripper is in (the last one they pressed for; unknown at an episode's
start), they press for it (+1 close, -1 open) for one step, alongside the stick input.

`rational` learns the interface from experience (per mode, persisting across episodes; `learner`
selects the model: `RLSInterfaceModel`, one map per mode, or `PositionalRLSInterfaceModel`, a map
that depends on the watched position); `expert` is the same person with the exact one-step effect
(`OperatorView.effect`). Neither knows which interface it drives: only its number of stick axes and
modes (as a participant is told).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lerobot_latent.foundations.operator_contract import Operator, OperatorInput, OperatorView
from lerobot_latent.foundations.operator_input import BUTTONS, DONE, GRIPPER, MODE
from lerobot_latent.operators.learner import PositionalRLSInterfaceModel, RLSInterfaceModel
from lerobot_latent.operators.population import OperatorParams

if TYPE_CHECKING:
    from lerobot_latent.operators.configuration_rational import RationalOperatorConfig

#: A mode's work left below this share of the remaining distance (or below the tolerance) no longer
#: keeps the person in that mode: they do the bigger job elsewhere first (without it, a person too
#: imprecise to finish one mode's part within the tolerance would never leave it).
LEAVE_SHARE = 0.25
#: The interface learners, by `RationalOperatorConfig.learner`.
LEARNERS: dict[str, type[RLSInterfaceModel]] = {
    "linear": RLSInterfaceModel,
    "positional": PositionalRLSInterfaceModel,
}
#: Input kinds in the operator's memory of its own inputs.
_STICK, _TOGGLE, _DONE = "stick", "toggle", "done"


def stick_grid(axes: int, directions: int, magnitudes: tuple[float, ...]) -> np.ndarray:
    """Candidate stick inputs `(n, axes)`: zero first, then every direction at every magnitude.

    Directions: ±1 for a 1-axis stick; `directions` evenly spaced angles for a 2-axis stick; the
    normalized non-zero points of `{-1, 0, 1}^axes` for more axes. All lie in `[-1, 1]`.
    """
    if axes < 1:
        raise ValueError(f"axes must be >= 1, got {axes}")
    if axes == 1:
        units = np.array([[1.0], [-1.0]])
    elif axes == 2:
        angles = 2.0 * np.pi * np.arange(directions) / directions
        units = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    else:
        points = np.array([p for p in itertools.product((-1.0, 0.0, 1.0), repeat=axes) if any(p)])
        units = points / np.linalg.norm(points, axis=1, keepdims=True)
    sticks = (units[:, None, :] * np.asarray(magnitudes, dtype=float)[None, :, None]).reshape(-1, axes)
    return np.concatenate([np.zeros((1, axes)), sticks])


@dataclass(frozen=True)
class _Issued:
    """One input the operator issued: what it intended, in which (believed) mode, and its kind."""

    latent: np.ndarray
    mode: int
    kind: str


class RationalOperator(Operator):
    """One simulated participant (see the module docstring); built by `RationalOperatorConfig.make`.

    Args:
        cfg: The operator's configuration (grid, buttons, learner; the population ranges are not used
            here, `params` are this participant's draw).
        params: This participant's parameters.
        axes: Stick axes.
        num_modes: Interface modes, cycled by a press of the mode button (mode 0 at each episode start).
        step_s: The env's step period in seconds.
        expert: Use `view.effect` (the exact one-step effect) instead of the learned model.
    """

    def __init__(
        self,
        cfg: RationalOperatorConfig,
        params: OperatorParams,
        axes: int,
        num_modes: int,
        step_s: float,
        expert: bool = False,
    ):
        if axes < 1 or num_modes < 1:
            raise ValueError(f"axes and num_modes must be >= 1, got axes={axes}, num_modes={num_modes}")
        if not (math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s must be the env's step period in seconds (> 0), got {step_s}")
        self.cfg, self.params = cfg, params
        self.axes, self.num_modes, self.step_s, self.expert = axes, num_modes, step_s, expert
        self.delay = params.delay_steps(step_s)
        self.confirm_steps = max(1, int(round(cfg.done_confirm_s / step_s)))
        self.switch_steps = max(2, int(round(cfg.switch_time_s / step_s)))  # press, release, wait
        self.horizon_steps = cfg.planning_horizon_s / step_s
        self.switch_cost = self.switch_steps / self.horizon_steps
        self.sticks = stick_grid(axes, cfg.directions, tuple(cfg.magnitudes))
        self.learner: RLSInterfaceModel | None = None  # built at the first view (its size)
        self._rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.mode = 0
        self._positions: list[np.ndarray] = []
        self._issued: list[_Issued] = []
        self._perceived = 0
        self._rest_from: int | None = None  # the first resting input once the final target is reached
        self._hold = 0
        self._wishes: list[float | None] = []  # the gripper wish of every view
        self._gripper: float | None = None  # the gripper state the person believes (their last press)

    # -- the person's model of the interface ---------------------------------------------------------

    def _predict(
        self, view: OperatorView, latents: np.ndarray, mode: int, position: np.ndarray
    ) -> np.ndarray:
        """The motion of inputs `latents` in `mode` from the watched `position` (the learner's belief;
        the expert's oracle gives it at the current state)."""
        if not self.expert:
            return self.learner.predict(latents, mode, position)
        if view.effect is None:
            raise ValueError(
                "the expert operator needs OperatorView.effect (the interface's one-step effect): run it "
                "in an OperatorEnv given the interface's checkpoint (--env.operator.interface=...), or use "
                "--env.operator.type=rational"
            )
        latents = np.atleast_2d(latents)
        effect = np.asarray(view.effect(latents, mode), dtype=float)
        if effect.shape != (latents.shape[0], self.learner.dim):
            raise ValueError(
                f"OperatorView.effect returned shape {effect.shape}, expected "
                f"({latents.shape[0]}, {self.learner.dim}) (one motion of `position` per input)"
            )
        return effect

    def _familiar(self, mode: int) -> bool:
        return self.expert or self.learner.familiar(mode)

    # -- one step ------------------------------------------------------------------------------------

    def act(self, view: OperatorView) -> OperatorInput:
        if self._rng is None:
            raise RuntimeError("call reset(rng) before act(view)")
        position = np.asarray(view.position, dtype=float).reshape(-1)
        target = np.asarray(view.target, dtype=float).reshape(-1)
        if position.shape != target.shape or position.size == 0:
            raise ValueError(
                f"OperatorView.position {position.shape} and target {target.shape} must be the same "
                "non-empty task-space shape"
            )
        if not (math.isfinite(view.tolerance) and view.tolerance > 0):
            raise ValueError(f"OperatorView.tolerance must be a finite distance > 0, got {view.tolerance}")
        if self.learner is None:
            self.learner = LEARNERS[self.cfg.learner](
                self.axes,
                position.size,
                self.num_modes,
                forgetting=self.params.forgetting(self.step_s),
                prior_variance=self.cfg.prior_variance,
            )
        elif position.size != self.learner.dim:
            raise ValueError(
                f"OperatorView.position has {position.size} dimensions; this operator watched "
                f"{self.learner.dim} before (one operator per task)"
            )
        if view.gripper is not None and view.gripper not in (-1.0, 1.0):
            raise ValueError(
                f"OperatorView.gripper must be +1 (closed), -1 (open) or None, got {view.gripper}"
            )
        self._positions.append(position)
        self._wishes.append(None if view.gripper is None else float(view.gripper))
        self._learn()
        latent, kind = self._choose(view, target)
        return self._issue(latent, kind, self._gripper_press())

    def _gripper_press(self) -> float:
        """The gripper button now: the wish seen a reaction time ago, if it differs from the belief."""
        wish = self._wishes[self._perceived]
        if wish is None or wish == self._gripper:
            return 0.0
        self._gripper = wish
        return wish

    def _learn(self) -> None:
        """Watch the step that has just become visible (a reaction time late) and learn from it."""
        seen = max(0, len(self._positions) - 1 - self.delay)
        if seen > self._perceived:
            self._perceived = seen
            issued = self._issued[seen - 1]
            if issued.kind == _STICK and not self.expert:
                before = self._positions[seen - 1]
                self.learner.update(issued.latent, issued.mode, self._positions[seen] - before, before)

    def _choose(self, view: OperatorView, target: np.ndarray) -> tuple[np.ndarray, str]:
        zero = np.zeros(self.axes)
        if self._hold > 0:  # after a press: release the button and wait out the switch (re-grip)
            self._hold -= 1
            return zero, _STICK
        seen = self._positions[self._perceived]
        estimate = seen.copy()
        pending = self._issued[self._perceived :]  # inputs whose effect is not visible yet
        for mode in sorted({issued.mode for issued in pending}):
            latents = np.stack([issued.latent for issued in pending if issued.mode == mode])
            estimate += self._predict(view, latents, mode, seen).sum(axis=0)
        if not (np.all(np.isfinite(estimate)) and np.all(np.isfinite(target))):
            self._rest_from = None
            return zero, _STICK
        error = target - estimate
        distance = float(np.linalg.norm(error))

        reached = max(distance, float(np.linalg.norm(target - seen))) <= (
            self.params.done_threshold * view.tolerance
        )
        if view.final and reached:  # there: rest the stick, and press done once it is seen to stay there
            if self._rest_from is None:
                self._rest_from = len(self._issued)
            if self._perceived - self._rest_from >= self.confirm_steps:
                self._rest_from = None
                return zero, _DONE
            return zero, _STICK
        self._rest_from = None

        modes = [(self.mode + k) % self.num_modes for k in range(self.num_modes)]
        steps = {
            m: self._predict(view, self.sticks, m, estimate)
            for m in modes
            if m == self.mode or self._familiar(m)
        }
        reach = max(float(np.linalg.norm(s, axis=1).max()) for s in steps.values())
        scale = max(min(reach, distance), 1e-6 * reach)
        progress = {
            m: (distance - np.linalg.norm(error - s, axis=1)) / scale if reach > 0 else np.zeros(len(s))
            for m, s in steps.items()
        }
        scores = progress[self.mode]
        if self.num_modes > 1 and self._familiar(self.mode):
            scores = np.append(
                scores, scores.max() + self._switch_gain(error, distance, view.tolerance, steps, reach, modes)
            )
        if math.isinf(self.params.beta):  # greedy: the best-scoring input (the first of equals)
            choice = int(np.argmax(scores))
        else:
            weights = np.exp(self.params.beta * (scores - scores.max()))
            choice = int(self._rng.choice(weights.size, p=weights / weights.sum()))
        if choice == len(self.sticks):
            return zero, _TOGGLE
        return self.sticks[choice], _STICK

    def _switch_gain(
        self,
        error: np.ndarray,
        distance: float,
        tolerance: float,
        steps: dict[int, np.ndarray],
        reach: float,
        modes: list[int],
    ) -> float:
        """How much better than the best stick input one press of the mode button is.

        Holding a mode's best input for the planning horizon would remove some of the remaining error
        (its *worth*, as a share of it: 1 for a mode not yet tried, the best conceivable) by moving some
        distance (its *work*). A press toward mode `mode + k` costs the share of the horizon that `k`
        switches take. While the current mode still has work (beyond the tolerance and `LEAVE_SHARE` of
        the remaining distance), leaving means coming back (`num_modes - k` more presses) to a job that
        still has to be done, so that pressing gains nothing; once its work is done, pressing gains the
        other mode's worth over the current one's.
        """
        horizon = self.horizon_steps
        scale = max(min(distance, horizon * reach), 1e-6 * horizon * reach)

        def worth_and_work(mode: int) -> tuple[float, float]:
            step = steps[mode]
            squared = (step**2).sum(axis=1)
            along = np.clip(
                np.divide(step @ error, squared, out=np.zeros(len(step)), where=squared > 0), 0, horizon
            )
            closest = np.linalg.norm(error - along[:, None] * step, axis=1)
            best = int(np.argmin(closest))
            return float(distance - closest[best]) / scale, float(along[best] * np.sqrt(squared[best]))

        if reach == 0:
            return -self.switch_cost
        worth, work = worth_and_work(self.mode)
        unfinished = min(1.0, work / max(tolerance, LEAVE_SHARE * distance))
        gains = []
        for k, mode in enumerate(modes[1:], start=1):
            other = worth_and_work(mode)[0] if mode in steps else 1.0
            leave = (1.0 - unfinished) * (other - worth) - unfinished * (
                self.num_modes - k
            ) * self.switch_cost
            gains.append(leave - k * self.switch_cost)
        return max(gains)

    def _issue(self, latent: np.ndarray, kind: str, gripper: float = 0.0) -> OperatorInput:
        """Record the intended input and return what reaches the stick (noisy, in `[-1, 1]`) and the
        buttons (`gripper`: the gripper button's press, +1, -1 or 0)."""
        self._issued.append(_Issued(latent.copy(), self.mode, kind))
        buttons = np.zeros(len(BUTTONS), dtype=np.float32)
        buttons[GRIPPER] = gripper
        if kind == _TOGGLE:
            buttons[MODE] = 1.0
            self.mode = (self.mode + 1) % self.num_modes
            self._hold = self.switch_steps - 1
        elif kind == _DONE:
            buttons[DONE] = 1.0
        magnitude = float(np.linalg.norm(latent))
        stick = latent + self.params.noise * magnitude * self._rng.standard_normal(self.axes)
        stick = np.clip(stick, -1.0, 1.0)
        return OperatorInput(latent=stick.astype(np.float32), buttons=buttons)
