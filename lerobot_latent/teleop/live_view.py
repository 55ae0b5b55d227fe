"""What a person sees of a `lerobot-latent-teleop` session: LeRobot's rerun live view and the video overlay.

The live view (`--display_data=true`) logs every step with LeRobot's `log_rerun_data`, as
`lerobot-teleoperate --display_data=true` does, on the `step` timeline (the session's step count):

- `observation.images.render`: the rendered frame the policy acted on (and `observation.images.<camera>`
  for a task observed through a camera);
- `observation.state_<i>`: the joint state (`agent_pos`), and `observation.environment_state_<i>` for
  tasks that have one;
- `observation.latent_<i>`: the stick input; `observation.buttons.gripper|mode|done`: the buttons;
- `observation.latent_calibrated_<i>`: for `latent_action` policies, the latent that is decoded (the stick
  clipped, aligned and calibrated, `stick_to_latent`);
- `action.a<i>`: the decoded command sent to the env.

The overlay (`--overlay=true`) draws the stick input and the interface's active mode into the bottom-left
corner of each saved video frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import torch
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE
from lerobot.utils.visualization_utils import init_rerun, log_rerun_data
from PIL import Image, ImageDraw

from lerobot_latent.foundations.operator_input import BUTTONS, GRIPPER, OBS_BUTTONS, OBS_LATENT
from lerobot_latent.policies.latent_action import LatentActionPolicy

#: The timeline of the live view.
TIMELINE = "step"
#: Entity prefix of the decoded latent of `latent_action` policies.
OBS_CALIBRATED_LATENT = f"{OBS_LATENT}_calibrated"


def start_live_view(file: Path | None, ip: str | None, port: int | None) -> None:
    """Start LeRobot's rerun logging: into `file` (an `.rrd` recording) if given, else as
    `lerobot-teleoperate` does (the remote viewer at `ip:port`, or a spawned local viewer)."""
    if file is None:
        init_rerun(session_name="teleoperation", ip=ip, port=port)
        return
    Path(file).parent.mkdir(parents=True, exist_ok=True)
    rr.init("teleoperation")
    rr.save(str(file))


def stop_live_view() -> None:
    """Flush and close the rerun recording."""
    rr.rerun_shutdown()


def calibrated_latent(policy: Any, batch: dict[str, Any]) -> np.ndarray | None:
    """The latent a `latent_action` policy decodes from the batch's stick input (row 0), `None` for other
    policies."""
    if not isinstance(policy, LatentActionPolicy):
        return None
    stick, _ = policy.operator_input(batch)
    with torch.inference_mode():
        return policy.model.stick_to_latent(torch.nan_to_num(stick))[0].cpu().numpy()


def active_mode(policy: Any) -> tuple[int, int] | None:
    """`(mode, number of modes)` of an interface with modes (row 0), `None` before its first step or for a
    policy without modes."""
    switcher = getattr(policy, "switcher", None)
    if switcher is None or switcher.mode.shape[0] == 0:
        return None
    return int(switcher.mode[0]), switcher.mode_map.n_modes


def log_step(
    step: int,
    observation: dict[str, Any],
    frame: np.ndarray | None,
    action: np.ndarray,
    latent: np.ndarray | None,
    compress_images: bool = False,
) -> None:
    """Log one step (row 0 of a batched env observation, the frame it shows and the action sent)."""
    rr.set_time(TIMELINE, sequence=step)
    entries: dict[str, Any] = {}
    pixels = observation.get("pixels", {})
    for camera, image in pixels.items() if isinstance(pixels, dict) else [("pixels", pixels)]:
        entries[f"observation.images.{camera}"] = np.asarray(image[0])
    if frame is not None:
        entries["observation.images.render"] = np.asarray(frame)
    entries[OBS_STATE] = np.asarray(observation["agent_pos"][0], dtype=np.float32)
    if "environment_state" in observation:
        entries[OBS_ENV_STATE] = np.asarray(observation["environment_state"][0], dtype=np.float32)
    entries[OBS_LATENT] = np.asarray(observation["latent"][0], dtype=np.float32)
    for name, value in zip(BUTTONS, observation["buttons"][0], strict=True):
        entries[f"{OBS_BUTTONS}.{name}"] = float(value)
    if latent is not None:
        entries[OBS_CALIBRATED_LATENT] = np.asarray(latent, dtype=np.float32)
    commands = {f"a{i}": float(value) for i, value in enumerate(action)}
    log_rerun_data(observation=entries, action=commands, compress_images=compress_images)


def draw_overlay(
    frame: np.ndarray,
    stick: np.ndarray,
    buttons: np.ndarray,
    mode: tuple[int, int] | None,
    control: str | None = None,
) -> np.ndarray:
    """`frame` with the stick input (a dot in a circle; a bar for a one-axis stick), the gripper button,
    for interfaces with modes the active mode and, for a guarded policy, who is in control (`control`,
    e.g. "fallback α 0.20") drawn into its bottom-left corner."""
    image = Image.fromarray(np.ascontiguousarray(frame[..., :3], dtype=np.uint8))
    draw = ImageDraw.Draw(image)
    height = image.height
    size = max(24, min(image.width, height) // 5)
    left, top = 6, height - size - 6
    center = np.array([left + size / 2, top + size / 2])
    radius = size / 2
    draw.rectangle([left - 3, top - 3, left + size + 3, top + size + 3], fill=(0, 0, 0))
    stick = np.clip(np.nan_to_num(np.asarray(stick, dtype=np.float64)), -1.0, 1.0)
    if stick.size == 1:
        draw.rectangle([left, center[1] - 3, left + size, center[1] + 3], outline=(160, 160, 160))
        tip = np.array([center[0] + stick[0] * radius, center[1]])
    else:
        draw.ellipse([left, top, left + size, top + size], outline=(160, 160, 160))
        tip = center + np.array([stick[0], -stick[1]]) * radius  # stick up is drawn up
    draw.line([*center, *tip], fill=(255, 200, 0), width=2)
    draw.ellipse([tip[0] - 3, tip[1] - 3, tip[0] + 3, tip[1] + 3], fill=(255, 200, 0))
    label = {1: "close", -1: "open"}.get(int(np.sign(np.round(buttons[GRIPPER]))), "")
    if mode is not None:
        label = f"mode {mode[0] + 1}/{mode[1]} {label}"
    if control is not None:
        label = f"{control} {label}"
    if label:
        position = (left + size + 8, top + size - 12)
        draw.rectangle(draw.textbbox(position, label.strip()), fill=(0, 0, 0))
        draw.text(position, label.strip(), fill=(255, 255, 255))
    out = np.array(image)
    return np.concatenate([out, frame[..., 3:]], axis=-1) if frame.shape[-1] > 3 else out
