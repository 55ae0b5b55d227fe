"""The gamepad path end to end without hardware: an SDL virtual controller, set through `ctypes` on the SDL
library that pygame loads, read by LeRobot's pygame `GamepadController` inside `latent_gamepad`."""

import ctypes
import logging
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.foundations.operator_input import OBS_BUTTONS, OBS_LATENT
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.teleop.devices import LatentGamepadConfig, LatentGamepadTeleop
from lerobot_latent.teleop.session import TeleopConfig, run_session

#: SDL_JOYSTICK_TYPE_GAMECONTROLLER, and an Xbox-like layout: 6 axes, 12 buttons, no hat.
GAMECONTROLLER, AXES, BUTTONS, HATS = 1, 6, 12, 0
#: pygame's axis value is SDL's Sint16 / 32768; its stick y axis points down.
X, Y = 0, 1
OPEN, CLOSE, MODE, DONE = 4, 5, 0, 3


def sdl_library_of_pygame() -> ctypes.CDLL:
    """The SDL 2 library that pygame has loaded (its `pygame.libs/` copy in PyPI's Linux wheels)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pygame's own pkg_resources deprecation warning
        pygame = pytest.importorskip("pygame", reason="pygame is not installed (pip install .[gamepad])")
    maps = Path("/proc/self/maps")
    loaded = {line.split()[-1] for line in maps.read_text().splitlines()} if maps.exists() else set()
    candidates = sorted(path for path in loaded if Path(path).name.startswith("libSDL2-2"))
    candidates += sorted(
        str(p) for p in (Path(pygame.__file__).parents[1] / "pygame.libs").glob("libSDL2-2*")
    )
    if not candidates:
        pytest.skip("cannot find the SDL library pygame loaded (checked /proc/self/maps and pygame.libs/)")
    sdl = ctypes.CDLL(candidates[0])
    if not hasattr(sdl, "SDL_JoystickAttachVirtual"):
        pytest.skip(f"pygame's SDL {pygame.get_sdl_version()} has no virtual joysticks (needs >= 2.0.14)")
    sdl.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
    sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
    sdl.SDL_JoystickOpen.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    sdl.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
    sdl.SDL_GetError.restype = ctypes.c_char_p
    return sdl


class VirtualGamepad:
    """One SDL virtual controller whose axes and buttons the test sets."""

    def __init__(self, sdl: ctypes.CDLL):
        import pygame

        pygame.init()
        pygame.joystick.init()
        self.sdl = sdl
        self.index = sdl.SDL_JoystickAttachVirtual(GAMECONTROLLER, AXES, BUTTONS, HATS)
        if self.index < 0:
            pytest.skip(f"SDL cannot attach a virtual joystick: {sdl.SDL_GetError().decode()}")
        self.handle = sdl.SDL_JoystickOpen(self.index)
        self.attached = True

    def axis(self, axis: int, value: float) -> None:
        """Deflect `axis` to `value` in [-1, 1] (pygame's reading)."""
        raw = int(np.clip(round(value * 32768), -32768, 32767))
        assert self.sdl.SDL_JoystickSetVirtualAxis(self.handle, axis, raw) == 0, self.sdl.SDL_GetError()

    def button(self, button: int, pressed: bool) -> None:
        assert self.sdl.SDL_JoystickSetVirtualButton(self.handle, button, int(pressed)) == 0

    def unplug(self) -> None:
        assert self.sdl.SDL_JoystickDetachVirtual(self.index) == 0, self.sdl.SDL_GetError()
        self.attached = False


@pytest.fixture
def pad(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    monkeypatch.setenv("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    pad = VirtualGamepad(sdl_library_of_pygame())
    yield pad
    import pygame

    pygame.quit()  # detaches what is left (SDL's joystick subsystem goes down with it)


@pytest.fixture
def gamepad(pad, tmp_path):
    device = LatentGamepadTeleop(LatentGamepadConfig(calibration_dir=tmp_path))
    device.connect()
    yield device
    device.disconnect()


def test_pygame_lists_the_virtual_controller(gamepad):
    joystick = gamepad.controller.joystick
    assert (joystick.get_numaxes(), joystick.get_numbuttons()) == (AXES, BUTTONS)


def test_stick_signs_and_deadband(pad, gamepad):
    pad.axis(X, 0.55)  # right
    pad.axis(Y, -0.55)  # up: pygame's y is negative
    action = gamepad.get_action()
    # The 0.1 deadband is rescaled away: (0.55 - 0.1) / 0.9 = 0.5 (to SDL's 1/32768 resolution).
    assert action["latent.0"] == pytest.approx(0.5, abs=1e-4)
    assert action["latent.1"] == pytest.approx(0.5, abs=1e-4)
    pad.axis(X, -1.0)  # left
    pad.axis(Y, 1.0)  # down
    action = gamepad.get_action()
    assert action["latent.0"] == pytest.approx(-1.0, abs=1e-4)
    assert action["latent.1"] == pytest.approx(-1.0, abs=1e-4)
    pad.axis(X, 0.09)  # drift inside the deadband
    pad.axis(Y, -0.09)
    action = gamepad.get_action()
    assert action["latent.0"] == 0.0 and action["latent.1"] == 0.0


def test_gripper_mode_and_done_buttons(pad, gamepad):
    assert gamepad.get_action() == {
        "latent.0": 0.0,
        "latent.1": 0.0,
        "gripper": 0.0,
        "mode": 0.0,
        "done": 0.0,
    }
    pad.button(CLOSE, True)
    assert gamepad.get_action()["gripper"] == 1.0
    pad.button(OPEN, True)  # both held: no change
    assert gamepad.get_action()["gripper"] == 0.0
    pad.button(CLOSE, False)
    assert gamepad.get_action()["gripper"] == -1.0
    pad.button(OPEN, False)
    pad.button(MODE, True)
    pad.button(DONE, True)
    action = gamepad.get_action()
    assert (action["mode"], action["done"], action["gripper"]) == (1.0, 1.0, 0.0)
    pad.button(MODE, False)
    pad.button(DONE, False)
    action = gamepad.get_action()
    assert (action["mode"], action["done"]) == (0.0, 0.0)


def test_a_stick_held_without_device_updates_keeps_its_command(pad, gamepad):
    """SDL keeps a device's last state until it reports a change: a stick held still for 200 ms (no
    update from the device) is the person's steady input, read fresh each time, not a stale reading."""
    pad.axis(X, 1.0)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    time.sleep(0.2)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    assert not gamepad.lost


def test_unplugged_controller_gives_zero_once_and_is_lost(pad, gamepad, caplog):
    pad.axis(X, 1.0)
    pad.button(CLOSE, True)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    pad.unplug()
    with caplog.at_level(logging.WARNING):
        actions = [gamepad.get_action() for _ in range(5)]
    assert all(not any(action.values()) for action in actions)
    assert gamepad.lost
    messages = [record.getMessage() for record in caplog.records if "disconnected" in record.getMessage()]
    assert len(messages) == 1 and "\n" not in messages[0]


def session_config(checkpoint: Path, output_dir: Path, **kwargs) -> TeleopConfig:
    policy = PreTrainedConfig.from_pretrained(checkpoint)
    policy.pretrained_path = Path(checkpoint)
    return TeleopConfig(
        env=PlanarSineEnvConfig(episode_length=20),
        teleop=LatentGamepadConfig(calibration_dir=output_dir / "calibration"),
        policy=policy,
        output_dir=output_dir,
        realtime=False,
        **kwargs,
    )


def test_done_button_ends_each_episode(pad, cae_checkpoint, tmp_path):
    pad.button(DONE, True)
    result = run_session(session_config(cae_checkpoint, tmp_path / "done", video=False, episodes=2))
    assert (result.episodes, result.steps) == (2, 2)  # done held at each reset: one step per episode


def test_unplugged_mid_session_sends_zero_then_stops_and_saves(
    pad, cae_checkpoint, tmp_path, monkeypatch, caplog
):
    class UnpluggedAfter(LatentGamepadTeleop):
        """The real gamepad path; the test unplugs the controller before the 7th read."""

        reads = 0

        def _read(self):
            self.reads += 1
            if self.reads == 7:
                pad.unplug()
            return super()._read()

    monkeypatch.setattr("lerobot_latent.teleop.session.make_device", lambda cfg: UnpluggedAfter(cfg))
    pad.axis(X, 0.55)
    cfg = session_config(cae_checkpoint, tmp_path / "unplugged", record=True, video=False, episodes=3)
    with caplog.at_level(logging.WARNING):
        result = run_session(cfg)
    # Reads: the reset's, then one per step; the 7th (after step 6) finds no controller, step 7 acts on
    # that zero input and the session stops there.
    assert (result.episodes, result.steps) == (1, 7)
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    assert dataset.meta.total_episodes == 1 and dataset.meta.total_frames == 7
    latents = np.stack([dataset[i][OBS_LATENT].numpy() for i in range(len(dataset))])
    np.testing.assert_allclose(latents[:6], 0.5, atol=1e-4)
    assert latents[6] == 0.0 and not dataset[6][OBS_BUTTONS].numpy().any()
    assert not dataset[6]["action"].numpy().any()  # the zero command
    gone = [record.getMessage() for record in caplog.records if "gone" in record.getMessage()]
    assert len(gone) == 1 and "\n" not in gone[0]
