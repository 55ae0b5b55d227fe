"""A test-only operator that reads the expert's oracle (`--env.operator.type=test_probing`).

It issues a slow scripted stick wave (no noise), presses the mode button at the steps given, and records,
for the input it issues, the oracle's predicted motion (`OperatorView.effect`) and the position it saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from lerobot_latent.foundations.operator_contract import Operator, OperatorConfig, OperatorInput, OperatorView
from lerobot_latent.foundations.operator_input import BUTTONS, MODE


class ProbingOperator(Operator):
    def __init__(self, axes: int, num_modes: int, presses: tuple[int, ...]):
        self.axes, self.num_modes, self.presses = axes, num_modes, presses
        self.log: list[dict] = []

    def reset(self, rng: np.random.Generator) -> None:
        self.t, self.mode = 0, 0

    def act(self, view: OperatorView) -> OperatorInput:
        buttons = np.zeros(len(BUTTONS), dtype=np.float32)
        if self.t in self.presses:
            buttons[MODE] = 1.0
            latent = np.zeros(self.axes, dtype=np.float32)
        else:
            angle = 0.15 * self.t + np.arange(self.axes)
            latent = (0.8 * np.cos(angle)).astype(np.float32)
        predicted = view.effect(latent[None], self.mode)[0]
        self.log.append(
            {
                "t": self.t,
                "latent": latent,
                "mode": self.mode,
                "position": view.position,
                "predicted": predicted,
                "pressed": bool(buttons[MODE]),
            }
        )
        if buttons[MODE]:
            self.mode = (self.mode + 1) % self.num_modes
        self.t += 1
        return OperatorInput(latent=latent, buttons=buttons)


@OperatorConfig.register_subclass("test_probing")
@dataclass
class ProbingOperatorConfig(OperatorConfig):
    interface: str | None = None
    presses: tuple[int, ...] = field(default_factory=tuple)
    expert: ClassVar[bool] = True

    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> ProbingOperator:
        return ProbingOperator(axes, num_modes, self.presses)
