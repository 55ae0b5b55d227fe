"""Mode-switching end-effector teleoperation: the stick drives a few twist components at a time.

A *mode* maps every stick axis onto one task-space twist component (`"x"`, `"-yaw"`, ...; `""` leaves an
axis unused). Pressing the mode button (its rising edge) cycles to the next mode, and the arm then holds
still for a dwell, as switching costs people time. `ModeSwitcher` keeps this state for a batch of
independent episodes (one per vectorized env).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A button counts as pressed above this value (buttons are 0 or 1).
PRESSED = 0.5


@dataclass(frozen=True)
class ModeMap:
    """The stick-to-twist matrices of every mode.

    Attributes:
        matrices: Shape `(n_modes, n_components, n_axes)`: twist = `matrices[mode] @ stick`, in twist units
            (m/s for linear components, rad/s for angular ones) at full deflection.
    """

    matrices: np.ndarray

    @classmethod
    def from_names(
        cls,
        modes: list[list[str]],
        components: tuple[str, ...],
        linear_dim: int,
        linear_speed: float,
        angular_speed: float,
    ) -> ModeMap:
        """Build the matrices from per-mode axis names (see the module docstring).

        Args:
            modes: For every mode, the component each stick axis drives (`"-name"` reverses it, `""`: none).
            components: The robot's twist components, in order.
            linear_dim: How many leading components are linear (driven at `linear_speed`).
            linear_speed: Linear speed at full deflection, m/s.
            angular_speed: Angular speed at full deflection, rad/s.
        """
        if not modes or any(len(mode) != len(modes[0]) for mode in modes) or not modes[0]:
            raise ValueError(
                f"--policy.modes needs at least one mode, every mode naming one component per stick axis "
                f"(the same number of axes in every mode), got {modes}."
            )
        matrices = np.zeros((len(modes), len(components), len(modes[0])))
        for m, mode in enumerate(modes):
            for axis, name in enumerate(mode):
                if name in ("", "none"):
                    continue
                sign, component = (-1.0, name[1:]) if name.startswith("-") else (1.0, name)
                if component not in components:
                    raise ValueError(
                        f"--policy.modes: unknown twist component {name!r} in mode {m}; this robot's "
                        f"components are {components} (prefix '-' to reverse, '' for an unused axis)."
                    )
                index = components.index(component)
                speed = linear_speed if index < linear_dim else angular_speed
                matrices[m, index, axis] = sign * speed
        return cls(matrices)

    @property
    def n_modes(self) -> int:
        return self.matrices.shape[0]

    @property
    def n_axes(self) -> int:
        return self.matrices.shape[2]


class ModeSwitcher:
    """The current mode and the remaining dwell of every episode of a batch.

    Args:
        mode_map: The modes' stick-to-twist matrices.
        dwell_steps: Control steps the arm holds still after a switch (the switch step included).
    """

    def __init__(self, mode_map: ModeMap, dwell_steps: int):
        self.mode_map = mode_map
        self.dwell_steps = dwell_steps
        self.reset()

    def reset(self) -> None:
        """Forget every episode (the next batch starts in mode 0, with no dwell)."""
        self.mode = np.zeros(0, dtype=int)
        self.dwell = np.zeros(0, dtype=int)
        self.was_pressed = np.zeros(0, dtype=bool)
        self.moving = np.zeros(0, dtype=bool)

    def _ensure(self, batch_size: int) -> None:
        if self.mode.shape[0] != batch_size:
            self.mode = np.zeros(batch_size, dtype=int)
            self.dwell = np.zeros(batch_size, dtype=int)
            self.was_pressed = np.zeros(batch_size, dtype=bool)

    def step(self, stick: np.ndarray, mode_button: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Advance one control step and return the twists, shape `(batch, n_components)`.

        Args:
            stick: Stick axes, shape `(batch, n_axes)`, clipped to `[-1, 1]`.
            mode_button: The mode button of every row, shape `(batch,)`.
            valid: Rows whose input is usable; the others keep their state and get a zero twist.
        """
        self._ensure(stick.shape[0])
        pressed = (mode_button > PRESSED) & valid
        switch = pressed & ~self.was_pressed
        self.was_pressed = np.where(valid, pressed, self.was_pressed)
        self.mode = np.where(switch, (self.mode + 1) % self.mode_map.n_modes, self.mode)
        self.dwell = np.where(switch, self.dwell_steps, self.dwell)
        moving = valid & (self.dwell == 0)
        #: Rows that were neither invalid nor in a dwell at the last step.
        self.moving = moving
        self.dwell = np.where(valid, np.maximum(self.dwell - 1, 0), self.dwell)
        twist = np.einsum("bca,ba->bc", self.mode_map.matrices[self.mode], np.clip(stick, -1.0, 1.0))
        return np.where(moving[:, None], twist, 0.0)

    def step_one(self, stick: np.ndarray, mode_button: float) -> np.ndarray:
        """`step` of a batch of one valid row, with scalar state updates: the twist `(n_components,)`."""
        self._ensure(1)
        pressed = bool(mode_button > PRESSED)
        if pressed and not self.was_pressed[0]:
            self.mode[0] = (self.mode[0] + 1) % self.mode_map.n_modes
            self.dwell[0] = self.dwell_steps
        self.was_pressed[0] = pressed
        dwell = int(self.dwell[0])
        self.moving = np.array([dwell == 0])
        self.dwell[0] = max(dwell - 1, 0)
        if dwell:
            return np.zeros(self.mode_map.matrices.shape[1])
        return self.mode_map.matrices[self.mode[0]].dot(np.clip(stick, -1.0, 1.0))

    def branch(self, rows: int, mode: int | None = None) -> ModeSwitcher:
        """A new switcher whose state is this one's row 0 repeated `rows` times (a fresh state if there is
        none yet), optionally in `mode` with no dwell (the mode once a switch to it is over); this
        switcher is left unchanged. For probing candidate inputs from one episode's state."""
        branch = ModeSwitcher(self.mode_map, self.dwell_steps)
        if self.mode.shape[0] > 0:
            branch.mode = np.repeat(self.mode[:1], rows)
            branch.dwell = np.repeat(self.dwell[:1], rows)
            branch.was_pressed = np.repeat(self.was_pressed[:1], rows)
        else:
            branch._ensure(rows)
        if mode is not None:
            if not 0 <= mode < self.mode_map.n_modes:
                raise ValueError(f"mode must be in [0, {self.mode_map.n_modes}), got {mode}.")
            branch.dwell = np.where(branch.mode == mode, branch.dwell, 0)
            branch.mode = np.full(rows, mode)
        return branch

    def driven(self) -> np.ndarray:
        """Which components each row's current mode drives, shape `(batch, n_components)`."""
        return np.any(self.mode_map.matrices[self.mode] != 0, axis=-1)
