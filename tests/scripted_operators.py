"""A test-only scripted operator (`--env.operator.type=test_scripted`), so the env tests need no real one.

Its stick input is a smooth random wave (from the episode's generator); it presses done once the final
sub-goal is within tolerance, or after `done_after` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_latent.foundations.operator_contract import Operator, OperatorConfig, OperatorInput, OperatorView
from lerobot_latent.foundations.operator_input import BUTTONS, DONE


class ScriptedOperator(Operator):
    def __init__(self, axes: int, seed: int, done_after: int, done_when_reached: bool):
        self.axes, self.seed = axes, seed
        self.done_after, self.done_when_reached = done_after, done_when_reached
        self.episodes = 0

    def reset(self, rng: np.random.Generator) -> None:
        self.phase = rng.uniform(0, 2 * np.pi, self.axes)
        self.t = 0
        self.episodes += 1

    def act(self, view: OperatorView) -> OperatorInput:
        latent = np.sin(0.3 * self.t + self.phase)
        reached = view.final and np.linalg.norm(view.position - view.target) <= view.tolerance
        buttons = np.zeros(len(BUTTONS))
        buttons[DONE] = float((self.done_when_reached and reached) or self.t >= self.done_after)
        self.t += 1
        return OperatorInput(latent=latent, buttons=buttons)


@OperatorConfig.register_subclass("test_scripted")
@dataclass
class ScriptedOperatorConfig(OperatorConfig):
    done_after: int = 10_000
    done_when_reached: bool = True

    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> ScriptedOperator:
        return ScriptedOperator(axes, seed, self.done_after, self.done_when_reached)
