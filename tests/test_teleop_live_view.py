"""`lerobot-latent-teleop --display_data=true`: LeRobot's rerun live view, written to an `.rrd` file and
read back; and the stick/mode overlay of the saved video."""

from pathlib import Path

import numpy as np
import pytest
import rerun.dataframe as rd
from lerobot.configs.policies import PreTrainedConfig

from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.teleop.live_view import draw_overlay
from lerobot_latent.teleop.session import TeleopConfig, run_session


def session_config(checkpoint: Path, output_dir: Path, **kwargs) -> TeleopConfig:
    policy = PreTrainedConfig.from_pretrained(checkpoint)
    policy.pretrained_path = Path(checkpoint)
    return TeleopConfig(
        env=PlanarSineEnvConfig(episode_length=8), policy=policy, output_dir=output_dir, **kwargs
    )


def scalars(recording: rd.Recording, entity: str) -> np.ndarray:
    """The `step`-indexed scalar series of one entity."""
    table = recording.view(index="step", contents=entity).select().read_all()
    return np.array([row[0] for row in table.column(f"{entity}:Scalars:scalars").to_pylist()])


def test_display_data_writes_the_session_to_an_rrd(cae_checkpoint, tmp_path):
    rrd = tmp_path / "live" / "session.rrd"
    cfg = session_config(
        cae_checkpoint, tmp_path / "session", video=False, display_data=True, display_file=rrd
    )
    result = run_session(cfg)
    recording = rd.load_recording(rrd)
    entities = {column.entity_path for column in recording.schema().component_columns()}
    assert {
        "/observation.images.render",
        "/observation.state_0",
        "/observation.state_1",
        "/observation.latent_0",
        "/observation.buttons.gripper",
        "/observation.buttons.mode",
        "/observation.buttons.done",
        "/observation.latent_calibrated_0",
        "/action.a0",
        "/action.a1",
    } <= entities
    stick, latent, command = (
        scalars(recording, f"/{name}")
        for name in ("observation.latent_0", "observation.latent_calibrated_0", "action.a0")
    )
    assert len(stick) == len(latent) == len(command) == result.steps
    assert np.abs(stick).max() > 0  # the simulated operator moved the stick
    # The decoded latent is the stick, calibrated: proportional to it with the checkpoint's positive scale.
    moving = np.abs(stick) > 1e-3
    ratio = latent[moving] / stick[moving]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-4)
    assert ratio[0] > 0


def test_display_without_a_viewer_or_file_is_an_error(cae_checkpoint, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="--display_file"):
        run_session(session_config(cae_checkpoint, tmp_path / "s", display_data=True))
    with pytest.raises(ValueError, match="--display_data=true"):
        session_config(cae_checkpoint, tmp_path / "s", display_file=tmp_path / "x.rrd")


def test_overlay_draws_the_stick_and_the_mode():
    frame = np.full((120, 160, 3), 255, dtype=np.uint8)
    right = draw_overlay(frame, np.array([1.0, 0.0]), np.zeros(3), mode=(1, 3))
    up = draw_overlay(frame, np.array([0.0, 1.0]), np.zeros(3), mode=None)
    assert right.shape == frame.shape and right.dtype == np.uint8
    corner = (slice(120 - 40, 120), slice(0, 40))
    assert (right[corner] != 255).any() and (frame == 255).all()  # drawn on a copy
    dot = np.array([255, 200, 0])

    def dot_center(image: np.ndarray) -> np.ndarray:
        rows, cols = np.nonzero((image == dot).all(-1))
        return np.array([rows.mean(), cols.mean()])

    # The stick's tip: right moves it right of the centre, up moves it up.
    assert dot_center(right)[1] > dot_center(up)[1] and dot_center(up)[0] < dot_center(right)[0]
    assert (right[:, 40:] != up[:, 40:]).any()  # the mode label, only where the interface has modes


def test_overlay_session_video_differs_from_the_plain_one(cae_checkpoint, tmp_path):
    import av

    def first_frame(path: Path) -> np.ndarray:
        with av.open(str(path)) as container:
            return next(container.decode(video=0)).to_ndarray(format="rgb24")

    plain = run_session(session_config(cae_checkpoint, tmp_path / "plain"))
    overlaid = run_session(session_config(cae_checkpoint, tmp_path / "overlay", overlay=True))
    a, b = first_frame(plain.video).astype(int), first_frame(overlaid.video).astype(int)
    height = a.shape[0]
    corner = np.abs(a[height // 2 :, : a.shape[1] // 3] - b[height // 2 :, : a.shape[1] // 3]).mean()
    rest = np.abs(a[: height // 2] - b[: height // 2]).mean()
    assert corner > 5 * max(rest, 0.1)
