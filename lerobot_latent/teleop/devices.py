"""Human input devices as LeRobot `Teleoperator`s that produce the operator input of an interface policy.

`LatentGamepadTeleop` (`latent_gamepad`, wrapping LeRobot's pygame `GamepadController`) and
`LatentKeyboardTeleop` (`latent_keyboard`, wrapping LeRobot's pynput `KeyboardTeleop`) read their device
and return what an env's operator returns (`OperatorInput`): stick axes in [-1, 1] and the buttons
(gripper, mode, done) of `lerobot_latent.foundations.operator_input.BUTTONS`.

Each raw reading goes through the same mapping (`map_axes`): pick and invert device axes (`axis_map`,
`invert`), a deadband rescaled so the output is continuous (`deadband`), a gain (`scale`), then clipping.
Safety, the input watchdog: the teleoperator records when its last successful device read began
(`last_read_s`). A read that fails (returns `None` or raises), or no successful read for longer than
`stale_input_s` (100 ms by default; a read that stalls counts from when it began), gives a zero stick and no
button press, with one log line, until reads resume (`input_live`; `lerobot-latent-teleop` reads the device
right before the policy acts). A device that goes away while connected (the gamepad's `JOYDEVICEREMOVED` or
a drop in pygame's joystick count, the keyboard's listener gone) raises `DeviceLostError` from the read and
sets `lost`: zero from then on, until reconnected. pygame (SDL) and pynput hold a device's last state until
it reports a change, so a stick held still is live input: a still hand on a silent device cannot be told
from a held stick, and the watchdog is on reads, not on changes. A device that cannot be found stops
`connect()` with `DeviceNotFoundError`, which names the alternatives (the other device,
`--teleop.type=sim`).

`LatentDeviceConfig` is also the choice registry of `lerobot-latent-teleop --teleop.type=...`:
`gamepad`, `keyboard` and `sim` (the env's own simulated operator).
"""

from __future__ import annotations

import abc
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator

from lerobot_latent.foundations.operator_contract import OperatorInput
from lerobot_latent.foundations.operator_input import BUTTONS, DONE, GRIPPER, MODE

#: How to pick each device in `lerobot-latent-teleop`.
TELEOP_FLAGS = {"gamepad": "--teleop.type=gamepad", "keyboard": "--teleop.type=keyboard"}
SIM_FLAG = "--teleop.type=sim"


class DeviceNotFoundError(RuntimeError):
    """The requested input device is not available (not installed, not plugged in, no display)."""


class DeviceLostError(RuntimeError):
    """The device went away while connected (unplugged): raised by a read, it makes the device `lost`."""


def missing_device_message(device: str, reason: str) -> str:
    """The error text for a missing `device`: the reason and the alternatives."""
    others = [flag for name, flag in TELEOP_FLAGS.items() if name != device]
    return (
        f"No {device} available: {reason}. Alternatives: {SIM_FLAG} (the simulated operator, headless) or "
        f"{' or '.join(others)}."
    )


def zero_input(axes: int) -> OperatorInput:
    """No stick deflection and no button pressed."""
    return OperatorInput(latent=np.zeros(axes, dtype=np.float32), buttons=np.zeros(len(BUTTONS), np.float32))


def map_axes(
    raw: np.ndarray, axis_map: list[int], invert: list[bool], deadband: float, scale: float
) -> np.ndarray:
    """Stick axes from a raw device reading.

    Axis i is `raw[axis_map[i]]`, negated where `invert[i]`; magnitudes below `deadband` become 0 and the
    rest is rescaled to start from 0 at the deadband (`sign(v)(|v| - d)/(1 - d)`); then multiplied by
    `scale` and clipped to [-1, 1]. Non-finite readings give 0.
    """
    raw = np.asarray(raw, dtype=np.float64)
    values = raw[np.asarray(axis_map, dtype=int)] * np.where(np.asarray(invert, dtype=bool), -1.0, 1.0)
    values = np.where(np.isfinite(values), values, 0.0)
    magnitude = np.clip(np.abs(values), 0.0, 1.0)
    shaped = np.where(magnitude < deadband, 0.0, (magnitude - deadband) / (1.0 - deadband))
    return np.clip(np.sign(values) * shaped * scale, -1.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class DeviceReading:
    """One raw reading of a device.

    Attributes:
        axes: Raw axis values (gamepad axes in [-1, 1]; keyboard: +1/-1 per pressed key of an axis pair).
        gripper: +1 close, -1 open, 0 no change.
        mode: The mode button is pressed.
        done: The done button is pressed.
    """

    axes: np.ndarray
    gripper: float
    mode: bool
    done: bool


@dataclass(kw_only=True)
class LatentDeviceConfig(TeleoperatorConfig):
    """`--teleop.type=gamepad|keyboard|sim` of `lerobot-latent-teleop` (a registry of its own)."""

    _choice_registry: ClassVar[dict[str, Any]] = {}


@LatentDeviceConfig.register_subclass("sim")
@dataclass(kw_only=True)
class SimDeviceConfig(LatentDeviceConfig):
    """No device: the env's own simulated operator (`--env.operator.*`) gives the input."""


@dataclass(kw_only=True)
class HumanDeviceConfig(LatentDeviceConfig):
    """Options shared by the human devices.

    Args:
        axis_map: Device axis feeding each stick axis (its length is the most stick axes it can drive).
        invert: Negate stick axis i (same length as `axis_map`).
        deadband: Raw magnitudes below this give 0 (stick drift); the rest is rescaled from 0.
        scale: Gain applied after the deadband (the result is clipped to [-1, 1]).
        stale_input_s: The input watchdog (s): with no successful device read for longer than this, the
            command is a zero stick and no button press until reads resume.
    """

    axis_map: list[int] = field(default_factory=lambda: [0, 1])
    invert: list[bool] = field(default_factory=lambda: [False, False])
    deadband: float = 0.1
    scale: float = 1.0
    stale_input_s: float = 0.1

    def __post_init__(self):
        if len(self.invert) != len(self.axis_map) or not self.axis_map:
            raise ValueError(
                f"--teleop.invert needs one entry per --teleop.axis_map entry, got {self.invert} for "
                f"{self.axis_map}."
            )
        if not 0.0 <= self.deadband < 1.0 or self.scale <= 0.0 or not self.stale_input_s > 0.0:
            raise ValueError(
                "--teleop.deadband must be in [0, 1), --teleop.scale and --teleop.stale_input_s positive; "
                f"got {self.deadband}, {self.scale}, {self.stale_input_s}."
            )


@TeleoperatorConfig.register_subclass("latent_gamepad")
@LatentDeviceConfig.register_subclass("gamepad")
@dataclass(kw_only=True)
class LatentGamepadConfig(HumanDeviceConfig):
    """A pygame gamepad. Defaults: left stick (axes 0, 1), up is positive (pygame's y axis points down).

    Args:
        close_button: Button closing the gripper (default RB on an Xbox layout).
        open_button: Button opening the gripper (LB).
        mode_button: Button cycling the interface's modes (A).
        done_button: Button ending the episode (Y).
    """

    invert: list[bool] = field(default_factory=lambda: [False, True])
    close_button: int = 5
    open_button: int = 4
    mode_button: int = 0
    done_button: int = 3


@TeleoperatorConfig.register_subclass("latent_keyboard")
@LatentDeviceConfig.register_subclass("keyboard")
@dataclass(kw_only=True)
class LatentKeyboardConfig(HumanDeviceConfig):
    """The keyboard (pynput, needs a display). Each raw axis is a key pair: `+1` while the first key is
    held, `-1` while the second is.

    Args:
        axis_keys: One two-letter string per raw axis, positive key first (default d/a and w/s).
        close_key: Closes the gripper.
        open_key: Opens the gripper.
        mode_key: Cycles the interface's modes.
        done_key: Ends the episode.
    """

    axis_keys: list[str] = field(default_factory=lambda: ["da", "ws"])
    deadband: float = 0.0
    close_key: str = "c"
    open_key: str = "o"
    mode_key: str = "m"
    done_key: str = "f"

    def __post_init__(self):
        super().__post_init__()
        if any(len(pair) != 2 for pair in self.axis_keys):
            raise ValueError(
                f"--teleop.axis_keys needs two keys per axis, e.g. ['da','ws']; got {self.axis_keys}."
            )


class LatentDeviceTeleop(Teleoperator, abc.ABC):
    """A human device producing the operator input (see the module docstring).

    Args:
        config: The device's options.
        clock: Monotonic clock (s) used to stamp and age readings (a fake one in tests).
    """

    config_class = HumanDeviceConfig
    name = "latent_device"

    def __init__(self, config: HumanDeviceConfig, clock: Callable[[], float] = time.monotonic):
        super().__init__(config)
        self.config = config
        self.clock = clock
        #: Clock time at which the last successful read began (`None` before the first).
        self.last_read_s: float | None = None
        #: The device went away while connected (a read raised `DeviceLostError`); lost until reconnected.
        self.lost = False
        #: Why the input is zero now (one log line when the first reason starts, one when none is left).
        self._zeroed: set[str] = set()

    @abc.abstractmethod
    def _connect_device(self) -> None:
        """Open the device; raise `DeviceNotFoundError` if there is none."""

    @abc.abstractmethod
    def _read(self) -> DeviceReading | None:
        """The device's current state; `None` (or any exception) if this read failed, `DeviceLostError` if
        the device is gone."""

    @abc.abstractmethod
    def _disconnect_device(self) -> None:
        """Release the device."""

    @property
    def num_axes(self) -> int:
        """Stick axes this device drives."""
        return len(self.config.axis_map)

    def input_age(self) -> float:
        """Seconds since the last successful read began (`inf` before the first one and once lost)."""
        if self.lost or self.last_read_s is None:
            return math.inf
        return self.clock() - self.last_read_s

    def input_live(self) -> bool:
        """The watchdog: whether the input may be acted on now (not lost, and the last successful read
        began at most `stale_input_s` ago; `operator_input` checks it after each read)."""
        age = self.input_age()
        if age <= self.config.stale_input_s:
            self._live("stale")
            return True
        if not self.lost:
            since = "yet" if math.isinf(age) else f"for {age * 1000:.0f} ms"
            self._zero(
                "stale", f"no successful read {since} (--teleop.stale_input_s={self.config.stale_input_s})"
            )
        return False

    def _zero(self, reason: str, why: str) -> None:
        """The input is zero for `reason`: log `why` (one line) if it was live until now."""
        if not self._zeroed:
            logging.warning(f"{self.name}: {why}; sending a zero stick and no button press.")
        self._zeroed.add(reason)

    def _live(self, reason: str) -> None:
        """`reason` no longer holds: log one line if the input is live again."""
        if reason in self._zeroed:
            self._zeroed.discard(reason)
            if not self._zeroed:
                logging.info(f"{self.name}: input live again.")

    def operator_input(self, axes: int | None = None) -> OperatorInput:
        """The input now, with `axes` stick axes (default all): zero if the read fails or is stale, or the
        device is lost or not connected (see the module docstring)."""
        axes = self.num_axes if axes is None else axes
        if axes > self.num_axes:
            raise ValueError(
                f"The env needs {axes} stick axes but --teleop.axis_map maps {self.num_axes}: "
                f"give {axes} entries (and as many in --teleop.invert)."
            )
        if not self.is_connected or self.lost:
            self._zero("connection", "not connected" if not self.lost else "the device is gone")
            return zero_input(axes)
        started = self.clock()
        try:
            reading = self._read()
            failure = "the device returned no state"
        except DeviceLostError as error:
            self.lost = True
            self._zero("connection", f"the device is gone ({error})")
            return zero_input(axes)
        except Exception as error:  # any failed read gives the zero command
            reading, failure = None, f"{type(error).__name__}: {error}".splitlines()[0]
        if reading is None:
            self._zero("failure", f"a device read failed ({failure})")
            return zero_input(axes)
        self._live("failure")
        self.last_read_s = started
        if not self.input_live():  # the read itself stalled
            return zero_input(axes)
        latent = map_axes(
            reading.axes, self.config.axis_map, self.config.invert, self.config.deadband, self.config.scale
        )[:axes]
        buttons = np.zeros(len(BUTTONS), dtype=np.float32)
        buttons[GRIPPER] = np.clip(reading.gripper, -1.0, 1.0)
        buttons[MODE] = float(reading.mode)
        buttons[DONE] = float(reading.done)
        return OperatorInput(latent=latent, buttons=buttons)

    @property
    def action_features(self) -> dict[str, type]:
        return {**{f"latent.{i}": float for i in range(self.num_axes)}, **dict.fromkeys(BUTTONS, float)}

    @property
    def feedback_features(self) -> dict:
        return {}

    def connect(self, calibrate: bool = True) -> None:
        self._connect_device()
        self.lost = False
        self.last_read_s = None
        self._zeroed.clear()

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate (the deadband handles stick drift)."""

    def configure(self) -> None:
        """Nothing to configure."""

    def get_action(self) -> dict[str, float]:
        command = self.operator_input()
        values = [*command.latent, *command.buttons]
        return {name: float(value) for name, value in zip(self.action_features, values, strict=True)}

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """The devices take no feedback."""

    def disconnect(self) -> None:
        self._disconnect_device()


class LatentGamepadTeleop(LatentDeviceTeleop):
    """A gamepad through LeRobot's pygame `GamepadController` (see `LatentGamepadConfig`)."""

    config_class = LatentGamepadConfig
    name = "latent_gamepad"

    def __init__(self, config: LatentGamepadConfig, clock: Callable[[], float] = time.monotonic):
        super().__init__(config, clock)
        self.controller = None
        #: Joysticks pygame listed at the last read (fewer, unexplained by removal events, is an unplug).
        self.joysticks = 0

    def _connect_device(self) -> None:
        try:
            import pygame
        except ImportError as error:
            raise DeviceNotFoundError(
                missing_device_message("gamepad", "pygame is not installed (pip install pygame)")
            ) from error
        from lerobot.teleoperators.gamepad.gamepad_utils import GamepadController

        controller = GamepadController(deadzone=0.0)
        controller.start()
        if controller.joystick is None:
            controller.stop()
            raise DeviceNotFoundError(missing_device_message("gamepad", "pygame detects no joystick"))
        self.controller = controller
        self.joysticks = pygame.joystick.get_count()

    @property
    def is_connected(self) -> bool:
        return self.controller is not None

    def _read(self) -> DeviceReading | None:
        """Pump pygame's events through LeRobot's `GamepadController.update()` and read the joystick. The
        joystick's `JOYDEVICEREMOVED` event is an unplug; so is pygame's joystick count dropping by more than
        the other joysticks' removal events say (an event taken by another pygame user)."""
        import pygame

        joystick = self.controller.joystick
        removed = [event.instance_id for event in pygame.event.get(pygame.JOYDEVICEREMOVED)]
        if joystick.get_instance_id() in removed:
            raise DeviceLostError("pygame reports the joystick removed")
        count = pygame.joystick.get_count()
        if count < self.joysticks - len(removed):
            raise DeviceLostError(f"pygame lists {count} joystick(s), {self.joysticks} at the last read")
        self.joysticks = count
        self.controller.update()
        if not joystick.get_init():
            return None
        axes = np.array([joystick.get_axis(i) for i in range(joystick.get_numaxes())], dtype=np.float32)
        cfg = self.config
        gripper = float(joystick.get_button(cfg.close_button)) - float(joystick.get_button(cfg.open_button))
        return DeviceReading(
            axes=axes,
            gripper=gripper,
            mode=bool(joystick.get_button(cfg.mode_button)),
            done=bool(joystick.get_button(cfg.done_button)),
        )

    def _disconnect_device(self) -> None:
        if self.controller is not None:
            self.controller.stop()
            self.controller = None


class LatentKeyboardTeleop(LatentDeviceTeleop):
    """The keyboard through LeRobot's pynput `KeyboardTeleop` (see `LatentKeyboardConfig`)."""

    config_class = LatentKeyboardConfig
    name = "latent_keyboard"

    def __init__(self, config: LatentKeyboardConfig, clock: Callable[[], float] = time.monotonic):
        super().__init__(config, clock)
        self.keyboard = None

    def _connect_device(self) -> None:
        from lerobot.teleoperators.keyboard import KeyboardTeleop, KeyboardTeleopConfig

        keyboard = KeyboardTeleop(
            KeyboardTeleopConfig(id=self.config.id, calibration_dir=self.config.calibration_dir)
        )
        keyboard.connect()
        if not keyboard.is_connected:
            raise DeviceNotFoundError(
                missing_device_message("keyboard", "pynput cannot listen to the keyboard (no display?)")
            )
        self.keyboard = keyboard

    @property
    def is_connected(self) -> bool:
        return self.keyboard is not None

    def _read(self) -> DeviceReading:
        if not self.keyboard.is_connected:
            raise DeviceLostError("the keyboard listener stopped")
        pressed = set(self.keyboard.get_action())
        cfg = self.config
        axes = np.array([float(pos in pressed) - float(neg in pressed) for pos, neg in cfg.axis_keys])
        return DeviceReading(
            axes=axes,
            gripper=float(cfg.close_key in pressed) - float(cfg.open_key in pressed),
            mode=cfg.mode_key in pressed,
            done=cfg.done_key in pressed,
        )

    def _disconnect_device(self) -> None:
        if self.keyboard is not None and self.keyboard.is_connected:
            self.keyboard.disconnect()
        self.keyboard = None


def make_device(
    config: LatentDeviceConfig, clock: Callable[[], float] = time.monotonic
) -> LatentDeviceTeleop:
    """The teleoperator of a human device config (not `sim`, which has no device)."""
    if isinstance(config, LatentGamepadConfig):
        return LatentGamepadTeleop(config, clock)
    if isinstance(config, LatentKeyboardConfig):
        return LatentKeyboardTeleop(config, clock)
    raise ValueError(f"--teleop.type={config.type} has no device; known devices: {sorted(TELEOP_FLAGS)}.")
