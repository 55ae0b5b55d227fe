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
        pygame.event.get()  # joysticks of earlier tests leave events behind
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
    update from the device) reads as the person's steady input. A still hand cannot be told from a silent
    device this way; the watchdog is on the reads (below)."""
    pad.axis(X, 1.0)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    time.sleep(0.2)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    assert not gamepad.lost


@pytest.mark.parametrize("seen_by", ["removed", "joystick(s)"])
def test_unplugged_controller_gives_zero_once_and_is_lost(pad, gamepad, caplog, seen_by):
    """Unplugged: pygame's `JOYDEVICEREMOVED` event says so, or (its event taken by another pygame user)
    the joystick count dropping below the count at connect."""
    import pygame

    pad.axis(X, 1.0)
    pad.button(CLOSE, True)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    pad.unplug()
    if seen_by == "joystick(s)":
        pygame.event.get(pygame.JOYDEVICEREMOVED)
    with caplog.at_level(logging.WARNING):
        actions = [gamepad.get_action() for _ in range(5)]
    assert all(not any(action.values()) for action in actions)
    assert gamepad.lost
    messages = [record.getMessage() for record in caplog.records if record.levelno >= logging.WARNING]
    assert len(messages) == 1 and "\n" not in messages[0] and seen_by in messages[0]


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clocked(pad, tmp_path):
    """The real gamepad path on a fake clock."""
    device = LatentGamepadTeleop(LatentGamepadConfig(calibration_dir=tmp_path), clock=FakeClock())
    device.connect()
    yield device
    device.disconnect()


def test_a_held_stick_is_zero_when_the_reads_stall(pad, clocked, monkeypatch, caplog):
    """The stick is held while LeRobot's `GamepadController.update()` (the event pump) stalls for 200 ms:
    that reading is zero (more than 100 ms since the read began), with one line; reads resume, so does the
    stick."""
    pad.axis(X, 1.0)
    pad.button(CLOSE, True)
    assert clocked.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    update = clocked.controller.update

    def stalled_update():
        clocked.clock.now += 0.2
        update()

    monkeypatch.setattr(clocked.controller, "update", stalled_update)
    with caplog.at_level(logging.WARNING):
        assert not any(clocked.get_action().values())
    monkeypatch.setattr(clocked.controller, "update", update)
    clocked.clock.now += 0.05
    action = clocked.get_action()
    assert action["latent.0"] == pytest.approx(1.0, abs=1e-4) and action["gripper"] == 1.0
    (message,) = [record.getMessage() for record in caplog.records]
    assert "200 ms" in message and not clocked.lost


def test_a_read_that_raises_is_zero_until_reads_resume(pad, clocked, monkeypatch, caplog):
    import pygame

    pad.axis(X, 1.0)
    update = clocked.controller.update

    def failing_update():
        raise pygame.error("Joystick not initialized")

    monkeypatch.setattr(clocked.controller, "update", failing_update)
    with caplog.at_level(logging.WARNING):
        assert not any(clocked.get_action().values()) and not any(clocked.get_action().values())
    (message,) = [record.getMessage() for record in caplog.records]
    assert "read failed (error: Joystick not initialized)" in message
    monkeypatch.setattr(clocked.controller, "update", update)
    assert clocked.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4) and not clocked.lost


def test_joydeviceremoved_is_an_unplug_and_another_joystick_leaving_is_not(pad, gamepad, caplog):
    """Another controller leaving (its own `JOYDEVICEREMOVED` explains the lower count) changes nothing;
    ours leaving is seen by its event."""
    second = VirtualGamepad(pad.sdl)
    pad.axis(X, 1.0)
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4)
    second.index = 1
    second.unplug()  # 2 joysticks at the last read, 1 now
    assert gamepad.get_action()["latent.0"] == pytest.approx(1.0, abs=1e-4) and not gamepad.lost
    third = VirtualGamepad(pad.sdl)
    pad.unplug()  # ours: SDL's device index 0
    with caplog.at_level(logging.WARNING):
        assert not any(gamepad.get_action().values())
    assert gamepad.lost
    (message,) = [record.getMessage() for record in caplog.records]
    assert "pygame reports the joystick removed" in message
    third.index = 0
    third.unplug()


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
        """The real gamepad path; the test unplugs the controller before the 7th read (the env's read in
        step 2: the reset's is read 1, then two per step, the session's and the env's)."""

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
    # Read 7 finds no controller; step 3 acts on the zero input and the session stops there.
    assert (result.episodes, result.steps) == (1, 4)
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    assert dataset.meta.total_episodes == 1 and dataset.meta.total_frames == 4
    latents = np.stack([dataset[i][OBS_LATENT].numpy() for i in range(len(dataset))])
    np.testing.assert_allclose(latents[:3], 0.5, atol=1e-4)
    assert latents[3] == 0.0 and not dataset[3][OBS_BUTTONS].numpy().any()
    assert not dataset[3]["action"].numpy().any()  # the zero command
    # One line from the device (the zero command), one from the session (it stops, the recording saved).
    unplugged, stopped = (rec.getMessage() for rec in caplog.records if rec.levelno >= logging.WARNING)
    assert "the device is gone (pygame reports the joystick removed)" in unplugged
    assert "the session stops" in stopped and "\n" not in unplugged + stopped


def test_a_session_zeroes_the_step_of_a_stalled_read(pad, cae_checkpoint, tmp_path, monkeypatch, caplog):
    """The stick is held through a session whose 10th read (the session's read before step 4: the reset's
    is read 1, then two per step) stalls for 200 ms (fake clock): step 4 records a zero stick and no button
    press, the steps around it the stick."""
    clock = FakeClock()

    class StallsOnce(LatentGamepadTeleop):
        reads = 0

        def _read(self):
            self.reads += 1
            clock.now += 0.2 if self.reads == 10 else 0.01
            return super()._read()

    monkeypatch.setattr("lerobot_latent.teleop.session.make_device", lambda cfg: StallsOnce(cfg, clock))
    pad.axis(X, 0.55)
    pad.button(CLOSE, True)
    cfg = session_config(cae_checkpoint, tmp_path / "stalled", record=True, video=False)
    with caplog.at_level(logging.WARNING):
        result = run_session(cfg)
    assert result.steps == 20  # the episode runs to its end
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    latents = np.stack([dataset[i][OBS_LATENT].numpy() for i in range(len(dataset))])
    buttons = np.stack([dataset[i][OBS_BUTTONS].numpy() for i in range(len(dataset))])
    stale = np.arange(20) == 4
    np.testing.assert_allclose(latents[~stale], 0.5, atol=1e-4)  # planar Sine: one stick axis
    assert not latents[stale].any() and not buttons[stale].any()
    assert (buttons[~stale, 0] == 1.0).all()
    stalls = [record.getMessage() for record in caplog.records if "no successful read" in record.getMessage()]
    assert len(stalls) == 1
