"""How the operator's joystick input travels from an environment to an interface policy.

An env with an operator (`lerobot_latent.operators`) emits the input twice in its observation:

- `robot_state = {"latent": axes, "buttons": buttons}`: LeRobot 0.4.4's `preprocess_observation` keeps
  only `pixels`, `agent_pos`, `environment_state` and `robot_state` (nested dicts pass unchanged), so
  this reaches the policy as `observation.robot_state`;
- `latent` and `buttons` at the top level: LeRobot >= 0.5 passes unknown keys through as
  `observation.latent` and `observation.buttons` directly (0.4.4 drops them).

`OperatorInputStep`, the first step of every interface policy's saved preprocessor, moves the 0.4.4
form onto `observation.latent` / `observation.buttons` (if those are not already there), so the policy
reads one key whatever the LeRobot version, and `lerobot-eval` needs no extra flags.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry

#: Policy observation keys of the joystick axes and of the buttons.
OBS_LATENT = "observation.latent"
OBS_BUTTONS = "observation.buttons"
#: The env observation key LeRobot 0.4.4 passes through as a nested dict, and where it puts it.
CARRIER = "robot_state"
OBS_CARRIER = f"observation.{CARRIER}"
#: The buttons a person has, in order: the gripper (+1 close, -1 open, 0 no change), the mode toggle
#: (1 while pressed) and "done" (1 while pressed).
BUTTONS = ("gripper", "mode", "done")
GRIPPER, MODE, DONE = range(len(BUTTONS))


def latch_gripper(button: np.ndarray, state: np.ndarray) -> np.ndarray:
    """The gripper state an interface holds after a gripper-button reading: +1 after a close press
    (button > 0.5), -1 after an open press (< -0.5), else (no press, or a non-finite reading) `state`.
    The state before any press is 0 ("no change")."""
    button = np.nan_to_num(np.asarray(button, dtype=np.float64), nan=0.0)
    return np.where(button > 0.5, 1.0, np.where(button < -0.5, -1.0, np.asarray(state, dtype=np.float64)))


def operator_observation(latent: np.ndarray, buttons: np.ndarray) -> dict[str, Any]:
    """The observation entries an env adds for one operator input (see the module docstring)."""
    latent = np.asarray(latent, dtype=np.float32)
    buttons = np.asarray(buttons, dtype=np.float32)
    return {
        CARRIER: {"latent": latent, "buttons": buttons},
        "latent": latent.copy(),
        "buttons": buttons.copy(),
    }


#: Vector observations an interface policy reads besides the operator's input.
REAL_KEYS = ("observation.state", "observation.environment_state")


def check_real(value: Any, key: str) -> None:
    """Raise a `ValueError` naming `key` unless `value` is a tensor or array-like of real numbers."""
    if isinstance(value, torch.Tensor):
        real, got = not (value.is_complex() or value.dtype == torch.bool), f"a {value.dtype} tensor"
    elif value is None:
        real, got = False, "None"
    else:
        try:
            array = np.asarray(value)
            real, got = array.dtype.kind in "fiu", f"{array.dtype} values"
        except (TypeError, ValueError):  # ragged nested lists
            real, got = False, f"a ragged {type(value).__name__}"
    if not real:
        raise ValueError(
            f"'{key}' must hold real numbers, got {got}: give it as a float tensor or array of shape "
            "(batch, width)."
        )


@dataclass
@ProcessorStepRegistry.register(name="operator_input")
class OperatorInputStep(ObservationProcessorStep):
    """Moves the operator's input from `observation.robot_state` onto `observation.latent` and
    `observation.buttons` (LeRobot 0.4.4's path); observations that already carry them are unchanged.
    Refuses, naming the key, a latent, buttons or state that is not real numbers (which LeRobot's next
    steps would fail on with a bare torch error)."""

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        for key in (OBS_LATENT, OBS_BUTTONS, *REAL_KEYS):
            if key in observation:
                check_real(observation[key], key)
        carrier = observation.get(OBS_CARRIER)
        if not isinstance(carrier, dict):
            return observation
        observation = dict(observation)
        for name, key in (("latent", OBS_LATENT), ("buttons", OBS_BUTTONS)):
            if key not in observation and name in carrier:
                observation[key] = torch.as_tensor(carrier[name], dtype=torch.float32)
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features
