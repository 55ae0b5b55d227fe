"""Human devices (mapping, stale and disconnected zeroing, missing devices) and `lerobot-latent-teleop`."""

import logging
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.foundations.operator_input import DONE, GRIPPER, MODE, OBS_BUTTONS, OBS_LATENT
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.teleop.devices import (
    DeviceLostError,
    DeviceNotFoundError,
    DeviceReading,
    HumanDeviceConfig,
    LatentDeviceTeleop,
    LatentGamepadConfig,
    LatentKeyboardConfig,
    make_device,
    map_axes,
)
from lerobot_latent.teleop.session import DeviceOperator, TeleopConfig, run_session, safe_action


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class FakeDevice(LatentDeviceTeleop):
    """A device whose reading (or failure) the test sets; a read takes `stall` seconds of the fake clock."""

    name = "fake"

    def __init__(self, config: HumanDeviceConfig, clock: FakeClock):
        super().__init__(config, clock)
        self.reading: DeviceReading | Exception | None = None
        self.stall = 0.0
        self.connected = False

    def _connect_device(self) -> None:
        self.connected = True

    def _read(self) -> DeviceReading | None:
        self.clock.now += self.stall
        if isinstance(self.reading, Exception):
            raise self.reading
        return self.reading

    def _disconnect_device(self) -> None:
        self.connected = False

    @property
    def is_connected(self) -> bool:
        return self.connected


def pressed(axes=(0.8, -0.5)) -> DeviceReading:
    return DeviceReading(axes=np.array(axes), gripper=1.0, mode=True, done=True)


@pytest.fixture
def device(tmp_path) -> FakeDevice:
    device = FakeDevice(HumanDeviceConfig(deadband=0.0, calibration_dir=tmp_path), FakeClock())
    device.connect()
    return device


def is_zero(command) -> bool:
    return not command.latent.any() and not command.buttons.any()


def warnings_of(caplog) -> list[str]:
    return [record.getMessage() for record in caplog.records if record.levelno >= logging.WARNING]


def test_a_read_within_stale_input_s_passes(device):
    device.reading, device.stall = pressed(), 0.05
    command = device.operator_input()
    np.testing.assert_allclose(command.latent, [0.8, -0.5], rtol=1e-6)
    assert command.buttons[GRIPPER] == 1.0 and command.buttons[MODE] == 1.0 and command.buttons[DONE] == 1.0
    assert device.input_age() == pytest.approx(0.05) and device.input_live()


def test_a_stalled_read_is_zero_once_and_reads_resuming_recover(device, caplog):
    """The device stops answering for 200 ms while the stick is held: the command is zero at once (the
    read's age counts from when it began), with one line, and live again when reads resume."""
    device.reading = pressed()
    assert not is_zero(device.operator_input())
    device.stall = 0.2
    with caplog.at_level(logging.INFO):
        assert is_zero(device.operator_input()) and is_zero(device.operator_input())
        device.stall = 0.0
        assert not is_zero(device.operator_input())
    assert len(warnings_of(caplog)) == 1 and "200 ms" in warnings_of(caplog)[0]
    assert any("live again" in record.getMessage() for record in caplog.records)


def test_input_is_not_live_once_the_last_read_is_older_than_stale_input_s(device, caplog):
    device.reading = pressed()
    device.operator_input()
    device.clock.now += 0.099
    assert device.input_live()
    device.clock.now += 0.002  # 101 ms since the read began
    with caplog.at_level(logging.WARNING):
        assert not device.input_live() and not device.input_live()
    assert len(warnings_of(caplog)) == 1 and "no successful read for 101 ms" in warnings_of(caplog)[0]
    device.operator_input()
    assert device.input_live()


@pytest.mark.parametrize("failure", [None, OSError("read timed out"), RuntimeError("no such device")])
def test_a_failed_read_is_zero_until_reads_resume(device, caplog, failure):
    device.reading = failure
    with caplog.at_level(logging.WARNING):
        assert is_zero(device.operator_input()) and is_zero(device.operator_input())
    (message,) = warnings_of(caplog)
    assert "read failed" in message and "\n" not in message
    assert not device.lost and not device.input_live()  # no successful read yet
    device.reading = pressed()
    assert not is_zero(device.operator_input())


def test_a_lost_device_stays_zero_until_reconnected(device, caplog):
    device.reading = DeviceLostError("unplugged")
    with caplog.at_level(logging.WARNING):
        assert is_zero(device.operator_input())
        device.reading = pressed()  # a lost device is not read again
        assert is_zero(device.operator_input()) and not device.input_live()
    assert device.lost and len(warnings_of(caplog)) == 1 and "gone (unplugged)" in warnings_of(caplog)[0]
    device.connect()
    assert not device.lost and not is_zero(device.operator_input())


def test_disconnected_device_is_zero(device):
    device.reading = pressed()
    device.disconnect()
    assert is_zero(device.operator_input())
    assert device.get_action() == {"latent.0": 0.0, "latent.1": 0.0, "gripper": 0.0, "mode": 0.0, "done": 0.0}


def test_axis_mapping_deadband_and_scale():
    raw = np.array([0.05, -0.55, 1.0])
    np.testing.assert_allclose(map_axes(raw, [1, 0], [True, False], 0.1, 1.0), [0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(map_axes(raw, [2, 1], [False, False], 0.0, 0.5), [0.5, -0.275], atol=1e-6)
    np.testing.assert_allclose(map_axes(raw, [2, 1], [False, False], 0.0, 4.0), [1.0, -1.0])
    np.testing.assert_allclose(map_axes(np.array([np.nan, 2.0]), [0, 1], [False, True], 0.1, 1.0), [0, -1])


def test_env_needing_more_axes_than_mapped_is_an_error(device):
    device.reading = pressed()
    with pytest.raises(ValueError, match="axis_map"):
        device.operator_input(axes=3)


@pytest.mark.parametrize(
    ("config", "alternative"), [(LatentGamepadConfig, "keyboard"), (LatentKeyboardConfig, "gamepad")]
)
def test_missing_device_names_the_alternatives(tmp_path, monkeypatch, config, alternative):
    monkeypatch.setitem(sys.modules, "pygame", None)  # not installed
    monkeypatch.setattr(
        "lerobot.teleoperators.keyboard.teleop_keyboard.PYNPUT_AVAILABLE", False
    )  # no display
    device = make_device(config(calibration_dir=tmp_path))
    with pytest.raises(DeviceNotFoundError, match="--teleop.type=sim") as error:
        device.connect()
    assert f"--teleop.type={alternative}" in str(error.value)


def test_bad_options_are_errors():
    with pytest.raises(ValueError, match="invert"):
        LatentGamepadConfig(axis_map=[0, 1, 2])
    with pytest.raises(ValueError, match="deadband"):
        LatentGamepadConfig(deadband=1.0)
    with pytest.raises(ValueError, match="stale_input_s"):
        LatentGamepadConfig(stale_input_s=0.0)


def test_actions_are_finite_and_within_limits():
    import gymnasium as gym

    space = gym.spaces.Box(-1.0, 1.0, shape=(2,))
    np.testing.assert_allclose(safe_action(np.array([3.0, -0.5]), space), [1.0, -0.5])
    with pytest.raises(RuntimeError, match="non-finite"):
        safe_action(np.array([np.nan, 0.0]), space)


def session_config(checkpoint: Path, output_dir: Path, **kwargs) -> TeleopConfig:
    from lerobot.configs.policies import PreTrainedConfig

    policy = PreTrainedConfig.from_pretrained(checkpoint)
    policy.pretrained_path = Path(checkpoint)
    return TeleopConfig(
        env=PlanarSineEnvConfig(episode_length=20), policy=policy, output_dir=output_dir, **kwargs
    )


def test_sim_session_writes_a_video_and_a_dataset(cae_checkpoint, tmp_path):
    result = run_session(session_config(cae_checkpoint, tmp_path / "session", record=True, episodes=2))
    assert result.episodes == 2 and 2 <= result.steps <= 40
    assert result.video.is_file() and result.video.stat().st_size > 1000
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    assert dataset.meta.total_episodes == 2 and dataset.meta.total_frames == result.steps
    assert dataset.features[OBS_LATENT]["shape"] == (1,) and dataset.features[OBS_BUTTONS]["shape"] == (3,)
    latents = np.stack([dataset[i][OBS_LATENT].numpy() for i in range(len(dataset))])
    assert np.all(np.abs(latents) <= 1.0) and np.abs(latents).max() > 0  # the operator moved the stick


def test_stopped_session_keeps_the_episode_so_far(cae_checkpoint, tmp_path):
    class StopAfter:
        """Set after a few polls, as Ctrl-C would be."""

        def __init__(self, polls: int):
            self.polls = polls

        def is_set(self) -> bool:
            self.polls -= 1
            return self.polls < 0

        def set(self) -> None:
            self.polls = 0

    cfg = session_config(cae_checkpoint, tmp_path / "stopped", record=True, video=False, episodes=3)
    result = run_session(cfg, stop=StopAfter(polls=6))
    assert result.video is None and result.episodes == 1
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    assert dataset.meta.total_episodes == 1 and dataset.meta.total_frames == result.steps > 0


def test_viewer_without_a_display_is_an_error(cae_checkpoint, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="no display"):
        run_session(session_config(cae_checkpoint, tmp_path / "viewer", display=True))


def test_device_input_reaches_the_recorded_observation(cae_checkpoint, tmp_path, monkeypatch):
    """A human device replaces the simulated operator: its mapped input is what the policy sees, and
    its done button ends the episode."""
    clock = FakeClock()

    class LiveDevice(FakeDevice):
        reads = 0

        def _read(self) -> DeviceReading:
            self.reads += 1
            return DeviceReading(np.array([-0.7]), gripper=0.0, mode=False, done=self.reads > 10)

    config = HumanDeviceConfig(axis_map=[0], invert=[True], deadband=0.0, scale=0.5, calibration_dir=tmp_path)
    monkeypatch.setattr("lerobot_latent.teleop.session.make_device", lambda cfg: LiveDevice(config, clock))
    cfg = session_config(cae_checkpoint, tmp_path / "device", record=True, video=False, realtime=False)
    cfg.teleop = LatentGamepadConfig(calibration_dir=tmp_path)
    result = run_session(cfg)
    # Reads: the reset's, then two per step (the session's before the policy acts, the env's in the step);
    # done from the 11th, the env's read of step 4.
    assert result.steps == 5
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    latents = np.stack([dataset[i][OBS_LATENT].numpy() for i in range(len(dataset))])
    np.testing.assert_allclose(latents, 0.35, rtol=1e-6)


def test_session_reads_before_acting_and_zeroes_a_stalled_read(cae_checkpoint, tmp_path, monkeypatch, caplog):
    """Reads: the reset's (1), then per step i the session's right before the policy acts (2i + 2) and the
    env's in the step (2i + 3). The session's read of step 3 stalls 200 ms: that step records a zero stick
    and no button press, with one line, and the next acts on the stick again. A 200 ms pause after the
    env's read of step 5 (a slow render) does not matter: the session reads again before acting."""
    clock = FakeClock()

    class StallingDevice(FakeDevice):
        reads = 0

        def _read(self) -> DeviceReading:
            self.reads += 1
            self.stall = 0.2 if self.reads == 8 else 0.0
            self.reading = DeviceReading(np.array([-0.7]), gripper=1.0, mode=False, done=self.reads >= 19)
            return super()._read()

    config = HumanDeviceConfig(axis_map=[0], invert=[True], deadband=0.0, calibration_dir=tmp_path)
    device = StallingDevice(config, clock)
    monkeypatch.setattr("lerobot_latent.teleop.session.make_device", lambda cfg: device)
    act = DeviceOperator.act

    def slow_after_read_13(self, view):
        command = act(self, view)
        clock.now += 0.2 if device.reads == 13 else 0.001
        return command

    monkeypatch.setattr(DeviceOperator, "act", slow_after_read_13)
    cfg = session_config(cae_checkpoint, tmp_path / "stale", record=True, video=False, realtime=False)
    cfg.teleop = LatentGamepadConfig(calibration_dir=tmp_path)
    with caplog.at_level(logging.WARNING):
        result = run_session(cfg)
    assert result.steps == 9  # done at read 19, the env's read of step 8
    dataset = LeRobotDataset("local/teleop", root=result.dataset)
    latents = np.stack([dataset[i][OBS_LATENT].numpy().reshape(-1)[0] for i in range(len(dataset))])
    grippers = np.stack([dataset[i][OBS_BUTTONS].numpy()[GRIPPER] for i in range(len(dataset))])
    stale = np.arange(9) == 3
    np.testing.assert_allclose(latents[~stale], 0.7, rtol=1e-6)
    assert not latents[stale].any() and not grippers[stale].any() and grippers[~stale].all()
    (message,) = warnings_of(caplog)
    assert "no successful read for 200 ms" in message
