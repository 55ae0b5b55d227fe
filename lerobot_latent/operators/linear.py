"""A known linear interface, to check simulated operators apart from any robot or learned model.

`LinearInterface` moves a point by `Δp = A_m u + b` for stick input `u` in mode `m` (modes cycle on
each press of the mode button, mode 0 at each episode start), optionally with a map that turns as the
point moves (an effect that changes with the state, as a learned latent action's does); `run_episode`
lets an operator drive it to a goal until it presses done or the time runs out. Tests and
`scripts/operator_linear.py` use it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lerobot_latent.foundations.operator_contract import Operator, OperatorView
from lerobot_latent.foundations.operator_input import DONE, MODE


@dataclass
class LinearInterface:
    """`Δp = A_m u + b` per step, with `maps = [A_0, A_1, ...]` of shape `(dim, axes)`.

    Attributes:
        maps: One `(dim, axes)` matrix per mode.
        bias: Motion per step with the stick at rest, `(dim,)` (zero if `None`).
        twist: For `dim == 2`: the maps turn by an angle that varies linearly with the position, `twist ·
            position[0]` radians for a number, `twist · position` for a pair (the angle's gradient, in
            radians per unit of position); 0: a constant map.
    """

    maps: list[np.ndarray]
    bias: np.ndarray | None = None
    twist: float | tuple[float, float] = 0.0

    def __post_init__(self) -> None:
        self.maps = [np.asarray(a, dtype=float) for a in self.maps]
        shape = self.maps[0].shape
        if any(a.shape != shape for a in self.maps):
            raise ValueError(f"every mode's map must have the same shape (dim, axes), got {shape} and others")
        self.bias = np.zeros(shape[0]) if self.bias is None else np.asarray(self.bias, dtype=float)
        gradient = np.atleast_1d(np.asarray(self.twist, dtype=float))
        if gradient.shape not in ((1,), (2,)):
            raise ValueError(f"twist must be a number or a pair (the angle's gradient), got {self.twist}")
        self._gradient = np.pad(gradient, (0, 2 - gradient.size))
        if np.any(self._gradient) and shape[0] != 2:
            raise ValueError(f"twist needs a 2-D point, the maps move {shape[0]} dimensions")

    @property
    def axes(self) -> int:
        return self.maps[0].shape[1]

    @property
    def num_modes(self) -> int:
        return len(self.maps)

    def map(self, mode: int, position: np.ndarray) -> np.ndarray:
        """The `(dim, axes)` map of `mode` at `position`."""
        if not np.any(self._gradient):
            return self.maps[mode]
        angle = float(self._gradient @ np.asarray(position, dtype=float))
        turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        return turn @ self.maps[mode]

    def step(self, position: np.ndarray, latent: np.ndarray, mode: int) -> np.ndarray:
        """The point after one step of input `latent` in `mode`."""
        return position + self.map(mode, position) @ latent + self.bias

    def oracle(self, position: np.ndarray) -> Callable[[np.ndarray, int], np.ndarray]:
        """The exact one-step effect at `position`, as `OperatorView.effect` (the expert's oracle)."""
        return lambda latents, mode: np.atleast_2d(latents) @ self.map(mode, position).T + self.bias


@dataclass(frozen=True)
class Episode:
    """What happened in one episode.

    Attributes:
        positions: The point at every step, `(T + 1, dim)`.
        latents: The stick input of every step, `(T, axes)`.
        buttons: The buttons of every step, `(T, 3)`.
        goal: The operator's final target.
        done_step: The step at which done was pressed, `None` if never.
    """

    positions: np.ndarray
    latents: np.ndarray
    buttons: np.ndarray
    goal: np.ndarray
    done_step: int | None

    @property
    def final_error(self) -> float:
        """Distance from the goal at the end (when done was pressed, or at the time limit)."""
        return float(np.linalg.norm(self.positions[-1] - self.goal))

    @property
    def path_length(self) -> float:
        """Length of the point's path."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())


def run_episode(
    operator: Operator,
    interface: LinearInterface,
    start: np.ndarray,
    goal: np.ndarray,
    tolerance: float,
    max_steps: int,
    rng: np.random.Generator,
    oracle: bool = False,
) -> Episode:
    """One episode: the operator drives `interface` from `start` toward `goal` (its final target).

    The episode ends when the operator presses done or after `max_steps`. With `oracle=True` the view
    carries the interface's exact effect (for the `expert` operator).
    """
    operator.reset(rng)
    position, goal = np.asarray(start, dtype=float).copy(), np.asarray(goal, dtype=float)
    mode, pressed, done_step = 0, False, None
    positions, latents, buttons = [position.copy()], [], []
    for step in range(max_steps):
        effect = interface.oracle(position.copy()) if oracle else None
        view = OperatorView(position.copy(), goal, tolerance, True, effect)
        action = operator.act(view)
        latents.append(action.latent)
        buttons.append(action.buttons)
        if action.buttons[DONE] > 0:
            done_step = step
            break
        if action.buttons[MODE] > 0 and not pressed:
            mode = (mode + 1) % interface.num_modes
        pressed = bool(action.buttons[MODE] > 0)
        position = interface.step(position, action.latent, mode)
        positions.append(position.copy())
    return Episode(
        np.array(positions),
        np.array(latents).reshape(-1, interface.axes),
        np.array(buttons).reshape(-1, 3),
        goal,
        done_step,
    )
