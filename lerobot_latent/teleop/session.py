"""`lerobot-latent-teleop`: drive an interface policy on a task with a gamepad, the keyboard or the
simulated operator, step by step.

Examples:
    lerobot-latent-teleop --policy.path=outputs/train/cvae/pretrained_model --env.type=robosuite_feed \
        --env.operator_axes=2 --teleop.type=gamepad
    lerobot-latent-teleop --policy.path=CKPT --env.type=planar_sine --teleop.type=sim --record=true \
        --output_dir=outputs/teleop/sine

The policy is loaded through the project's safe checks (`refuse_unsafe_processors`) and LeRobot's
factories, with its saved pre/post-processors. The env is the task's own evaluation env (`gym_kwargs`,
one-env `SyncVectorEnv` as `lerobot-eval` builds it); with a human device the env's simulated operator is
replaced by the device (`DeviceOperator`), so its input reaches the observation exactly as the operator
wrapper places it (`operator_observation`), and the done button ends the episode. Each step runs
LeRobot's observation path (`preprocess_observation`, env and policy preprocessors), `select_action`,
the postprocessor (which clips) and a final check against the env's action space.

A policy with a guard (`--policy.guard`, docs/guard.md) prints every hand-over ("step 41: the guard
hands control to the fallback (α 0.40)" and back), and `--overlay=true` shows who is in control.

Outputs in `--output_dir`: `session.mp4` (the rendered frames, `--video=true`, with the stick and mode
drawn in with `--overlay=true`) and, with `--record=true`, a LeRobotDataset in `dataset/` holding state,
environment state, action, `observation.latent` and `observation.buttons`. Ctrl-C (or SIGTERM) stops after
the current step and leaves a finalized dataset with every episode so far (the interrupted one included)
and the video; so does a device unplugged mid-session, after one step with its zero command.

The input watchdog: the session reads the device right before the policy acts on an observation (not
before the step's render or a realtime pause; the env's own read in the step gives its done button), so the
input is as fresh as the device. A read that fails or raises, or no successful read within
`--teleop.stale_input_s` (a read that stalled), makes the stick and buttons the policy sees, and the
session records, zero (`LatentDeviceTeleop.operator_input`).

`--display_data=true` logs each step to rerun as `lerobot-teleoperate --display_data=true` does (the
entities are listed in `lerobot_latent.teleop.live_view`): to a spawned viewer, to a remote one
(`--display_ip`, `--display_port`) or to an `.rrd` file (`--display_file`, open it with `rerun FILE`).
"""

import logging
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env_pre_post_processors
from lerobot.envs.utils import add_envs_task, preprocess_observation
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot.utils.import_utils import register_third_party_plugins
from lerobot.utils.io_utils import write_video
from lerobot.utils.utils import init_logging
from tqdm import tqdm

import lerobot_policy_latent_action  # noqa: F401  (registers the policy and env types)
from lerobot_latent.foundations.checkpoint_files import refuse_unsafe_processors
from lerobot_latent.foundations.cli import run_cli
from lerobot_latent.foundations.operator_contract import Operator, OperatorConfig, OperatorInput, OperatorView
from lerobot_latent.foundations.operator_input import BUTTONS, OBS_BUTTONS, OBS_LATENT, operator_observation
from lerobot_latent.foundations.policy_config import load_policy_config
from lerobot_latent.policies.latent_action.guard import in_control
from lerobot_latent.recording.episodes import save_episode
from lerobot_latent.recording.interrupt import StopFlag, stop_on_signals
from lerobot_latent.tasks.base import LatentTaskConfig
from lerobot_latent.tasks.robosuite import RobosuiteTaskConfig
from lerobot_latent.teleop.devices import (
    DeviceNotFoundError,
    LatentDeviceConfig,
    LatentDeviceTeleop,
    SimDeviceConfig,
    make_device,
)
from lerobot_latent.teleop.live_view import (
    active_mode,
    calibrated_latent,
    draw_overlay,
    log_step,
    start_live_view,
    stop_live_view,
)


class DeviceOperator(Operator):
    """A human device in the place of the simulated operator: every step it returns the device's input."""

    def __init__(self, device: LatentDeviceTeleop, axes: int):
        self.device = device
        self.axes = axes

    def reset(self, rng: np.random.Generator) -> None:
        """A person needs no reset."""

    def act(self, view: OperatorView) -> OperatorInput:
        return self.device.operator_input(self.axes)


@dataclass
class DeviceOperatorConfig(OperatorConfig):
    """Puts a connected device into `OperatorEnv` (built by the session, not a `--env.operator.type`)."""

    device: LatentDeviceTeleop | None = None

    def __deepcopy__(self, memo: dict) -> "DeviceOperatorConfig":
        """The open device is shared, not copied: `gym.make` deep-copies the env's kwargs into its spec
        (a pygame joystick cannot be copied, and a copy would not be the connected device)."""
        return self

    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> DeviceOperator:
        return DeviceOperator(self.device, axes)


@dataclass
class TeleopConfig:
    """`lerobot-latent-teleop` flags.

    Args:
        env: The task (`--env.type=...`, with its `--env.operator.*` for `--teleop.type=sim`).
        teleop: The input device: `gamepad`, `keyboard` or `sim` (the env's simulated operator).
        policy: The interface policy (`--policy.path=...`).
        episodes: Episodes in the session.
        seed: Reset seed of the first episode (episode i uses `seed + i`).
        output_dir: Where the video and the dataset go.
        video: Save the rendered frames as `output_dir/session.mp4`.
        record: Save the session as a LeRobotDataset in `output_dir/dataset`.
        repo_id: The dataset's repo id.
        display: Open the MuJoCo viewer (robosuite tasks): `None` when a display exists.
        realtime: Pace steps at the task's fps: `None` for human devices (the sim runs as fast as it can).
        overlay: Draw the stick input and the active mode into the saved video.
        display_data: Log each step to rerun (LeRobot's live view, see `live_view`).
        display_file: With `display_data`, write the rerun recording to this `.rrd` file instead of
            opening a viewer (headless machines).
        display_ip: With `display_data`, the IP of a remote rerun viewer.
        display_port: With `display_data`, the port of that viewer.
        display_compressed_images: Send the images to rerun JPEG-compressed.
    """

    env: EnvConfig
    teleop: LatentDeviceConfig = field(default_factory=SimDeviceConfig)
    policy: PreTrainedConfig | None = None
    episodes: int = 1
    seed: int = 0
    output_dir: Path = Path("outputs/teleop")
    video: bool = True
    record: bool = False
    repo_id: str = "local/teleop"
    display: bool | None = None
    realtime: bool | None = None
    overlay: bool = False
    display_data: bool = False
    display_file: Path | None = None
    display_ip: str | None = None
    display_port: int | None = None
    display_compressed_images: bool = False

    def __post_init__(self):
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            self.policy = load_policy_config(policy_path, cli_overrides=parser.get_cli_overrides("policy"))
            self.policy.pretrained_path = Path(policy_path)
        if not isinstance(self.env, LatentTaskConfig):
            raise ValueError(f"--env.type must be a lerobot-latent task, got {self.env.type!r}.")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be positive, got {self.episodes}.")
        self.output_dir = Path(self.output_dir)
        if not self.display_data and (self.display_file or self.display_ip or self.display_port):
            raise ValueError("--display_file, --display_ip and --display_port need --display_data=true.")

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


@dataclass
class SessionResult:
    """What a session produced."""

    episodes: int
    steps: int
    successes: list[bool]
    video: Path | None
    dataset: Path | None


def display_available() -> bool:
    """Whether an on-screen window can be opened."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def safe_action(action: np.ndarray, space: gym.spaces.Box) -> np.ndarray:
    """The command to send: an error if any entry is non-finite, else clipped to the env's limits."""
    action = np.asarray(action, dtype=np.float32)
    if not np.all(np.isfinite(action)):
        raise RuntimeError(f"The policy produced a non-finite action {action}; nothing was sent.")
    return np.clip(action, space.low, space.high).astype(np.float32)


def load_policy(cfg: TeleopConfig) -> tuple[Any, tuple]:
    """The policy and its four processors (env pre/post, policy pre/post), as `lerobot-eval` loads them."""
    if cfg.policy is None or cfg.policy.pretrained_path is None:
        raise ValueError("--policy.path=<pretrained_model dir> is required.")
    refuse_unsafe_processors(cfg.policy.pretrained_path)
    cfg.policy.device = "cpu"
    policy = make_policy(cfg=cfg.policy, env_cfg=cfg.env).eval()
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=cfg.policy, pretrained_path=cfg.policy.pretrained_path
    )
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_cfg=cfg.env, policy_cfg=cfg.policy)
    return policy, (env_preprocessor, env_postprocessor, preprocessor, postprocessor)


def make_session_env(
    cfg: TeleopConfig, device: LatentDeviceTeleop | None, viewer: bool
) -> gym.vector.VectorEnv:
    """One env as `lerobot-eval` makes it, with the device as its operator and the viewer if asked."""
    kwargs = {**cfg.env.gym_kwargs, "render_mode": "rgb_array" if cfg.video or cfg.display_data else None}
    if device is not None:
        kwargs["operator"] = DeviceOperatorConfig(device=device)
    if viewer:
        kwargs["has_renderer"] = True
    return gym.vector.SyncVectorEnv(
        [lambda: gym.make(cfg.env.gym_id, disable_env_checker=cfg.env.disable_env_checker, **kwargs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )


def session_features(observation: dict[str, np.ndarray], action_dim: int) -> dict[str, dict]:
    """LeRobot features of a recorded session (from the first batched observation)."""

    def vector(names: list[str]) -> dict[str, Any]:
        return {"dtype": "float32", "shape": (len(names),), "names": names}

    features = {
        OBS_STATE: vector([f"q{i}" for i in range(observation["agent_pos"].shape[-1])]),
        OBS_LATENT: vector([f"z{i}" for i in range(observation["latent"].shape[-1])]),
        OBS_BUTTONS: vector(list(BUTTONS)),
        ACTION: vector([f"a{i}" for i in range(action_dim)]),
    }
    if "environment_state" in observation:
        features[OBS_ENV_STATE] = vector([f"e{i}" for i in range(observation["environment_state"].shape[-1])])
    return features


def session_frame(observation: dict[str, np.ndarray], action: np.ndarray, task: str) -> dict[str, Any]:
    """One dataset frame: the observation the policy acted on and the action sent."""
    frame = {
        OBS_STATE: observation["agent_pos"][0].astype(np.float32),
        OBS_LATENT: observation["latent"][0].astype(np.float32),
        OBS_BUTTONS: observation["buttons"][0].astype(np.float32),
        ACTION: action.astype(np.float32),
        "task": task,
    }
    if "environment_state" in observation:
        frame[OBS_ENV_STATE] = observation["environment_state"][0].astype(np.float32)
    return frame


def run_session(cfg: TeleopConfig, stop: StopFlag | None = None) -> SessionResult:
    """Run the session (see the module docstring); `stop` ends it after the current step."""
    stop = threading.Event() if stop is None else stop
    human = not isinstance(cfg.teleop, SimDeviceConfig)
    if not human and not cfg.env.has_operator:
        raise ValueError("--teleop.type=sim needs the env's operator: drop --env.operator.type=none.")
    viewer = display_available() if cfg.display is None else cfg.display
    if viewer and not display_available():
        raise ValueError("--display=true but no display exists (DISPLAY unset): drop it to run headless.")
    realtime = human if cfg.realtime is None else cfg.realtime
    remote_viewer = cfg.display_ip is not None and cfg.display_port is not None
    if cfg.display_data and cfg.display_file is None and not remote_viewer and not display_available():
        raise ValueError(
            "--display_data=true but no display exists for the rerun viewer: add "
            "--display_file=session.rrd (open it later with `rerun session.rrd`) or "
            "--display_ip/--display_port."
        )
    device = None
    if human:
        device = make_device(cfg.teleop)
        device.connect()
    try:
        policy, (env_pre, env_post, pre, post) = load_policy(cfg)
    except Exception:
        if device is not None:
            device.disconnect()
        raise
    env = None
    dataset = None
    frames: list[np.ndarray] = []
    successes: list[bool] = []
    steps = 0
    task = f"teleoperate {cfg.env.type}"
    rendering = cfg.video or cfg.display_data
    device_lost = False
    paced = time.perf_counter()
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    try:
        if cfg.display_data:
            start_live_view(cfg.display_file, cfg.display_ip, cfg.display_port)
        env = make_session_env(cfg, device, viewer and isinstance(cfg.env, RobosuiteTaskConfig))
        if viewer and not isinstance(cfg.env, RobosuiteTaskConfig):
            logging.info("No MuJoCo viewer for planar tasks; the video shows the session.")
        for episode in range(cfg.episodes):
            if stop.is_set() or device_lost:
                break
            policy.reset()
            observation, info = env.reset(seed=[cfg.seed + episode])
            if cfg.record and dataset is None:
                dataset = LeRobotDataset.create(
                    repo_id=cfg.repo_id,
                    fps=cfg.env.fps,
                    features=session_features(observation, env.single_action_space.shape[0]),
                    root=cfg.output_dir / "dataset",
                    robot_type=cfg.env.robot_type,
                    use_videos=False,
                )
            frame = env.call("render")[0] if rendering else None
            if cfg.video:
                frames.append(overlaid(cfg, frame, observation, policy))
            done, success, episode_steps, owner = False, False, 0, "latent"
            progress = tqdm(total=cfg.env.episode_length, desc=f"episode {episode}", leave=False)
            while not done and not stop.is_set():
                if realtime:  # pace the steps first: the device is read after the pause
                    time.sleep(max(0.0, paced + 1.0 / cfg.env.fps - time.perf_counter()))
                    paced = time.perf_counter()
                if device is not None:  # the input right before the policy acts (see the module docstring)
                    command = device.operator_input(observation["latent"].shape[-1])
                    observation = with_input(observation, command)
                device_lost = device is not None and device.lost
                batch = preprocess_observation(observation)
                batch = pre(env_pre(add_envs_task(env, batch)))
                with torch.inference_mode():
                    action = post(policy.select_action(batch))
                owner = announce_hand_over(policy, owner, episode_steps)
                action = env_post({ACTION: action})[ACTION].to("cpu").numpy()
                action = safe_action(action[0], env.single_action_space)
                if dataset is not None:
                    dataset.add_frame(session_frame(observation, action, task))
                if cfg.display_data:
                    latent = calibrated_latent(policy, batch)
                    compress = cfg.display_compressed_images or remote_viewer
                    log_step(steps + episode_steps, observation, frame, action, latent, compress)
                observation, _, terminated, truncated, info = env.step(action[None])
                # A lost device gave this step's zero command; the session ends with it.
                ended = bool(terminated[0] or truncated[0])
                success = bool(info["final_info"]["is_success"][0]) if ended else bool(info["is_success"][0])
                done = ended or device_lost
                episode_steps += 1
                progress.update()
                frame = env.call("render")[0] if rendering else None
                if cfg.video:
                    frames.append(overlaid(cfg, frame, observation, policy))
                if viewer and isinstance(cfg.env, RobosuiteTaskConfig):
                    env.envs[0].unwrapped.task_env.render()
            progress.close()
            steps += episode_steps
            successes.append(success)
            logging.info(f"episode {episode}: {episode_steps} steps, success={success}")
            if device_lost:
                logging.warning(f"{device.name} is gone: the session stops; the episodes so far are saved.")
            if dataset is not None and episode_steps > 0:
                save_episode(dataset)
    finally:
        if cfg.display_data:
            stop_live_view()
        if dataset is not None:
            dataset.finalize()
        if env is not None:
            env.close()
        if device is not None:
            device.disconnect()
        video = None
        if cfg.video and frames:
            video = cfg.output_dir / "session.mp4"
            write_video(str(video), np.stack(frames), cfg.env.fps)
    return SessionResult(
        episodes=len(successes),
        steps=steps,
        successes=successes,
        video=video,
        dataset=None if dataset is None else cfg.output_dir / "dataset",
    )


def with_input(observation: dict[str, Any], command: OperatorInput) -> dict[str, Any]:
    """The batched (one env) observation with `command` as the operator's input."""
    return {**observation, **operator_observation(command.latent[None], command.buttons[None])}


def guard_control(policy: Any) -> tuple[str, float] | None:
    """Who drives the arm under a guarded policy after its last step (`in_control`) and α; `None`
    without a guard or before its first step."""
    alpha = getattr(policy, "guard_alpha", None)
    return None if alpha is None else (in_control(float(alpha[0])), float(alpha[0]))


def announce_hand_over(policy: Any, owner: str, step: int) -> str:
    """Print a hand-over of a guarded policy (the guard takes over, or gives the latent action back);
    return who is in control now."""
    control = guard_control(policy)
    if control is None or control[0] == owner:
        return owner
    tqdm.write(f"step {step}: the guard hands control to the {control[0]} (α {control[1]:.2f})")
    return control[0]


def overlaid(
    cfg: TeleopConfig, frame: np.ndarray, observation: dict[str, np.ndarray], policy: Any
) -> np.ndarray:
    """The video frame, with the stick input, the active mode and (guarded policies) who is in control
    drawn in if `--overlay=true`."""
    if not cfg.overlay:
        return frame
    control = guard_control(policy)
    label = None if control is None else f"{control[0]} α {control[1]:.2f}"
    return draw_overlay(
        frame, observation["latent"][0], observation["buttons"][0], active_mode(policy), label
    )


@parser.wrap()
def teleop(cfg: TeleopConfig) -> SessionResult:
    """Run a session, Ctrl-C safe."""
    with stop_on_signals(threading.Event()) as stop:
        try:
            result = run_session(cfg, stop)
        except DeviceNotFoundError as error:
            raise SystemExit(str(error)) from None
    print(
        f"{result.episodes} episode(s), {result.steps} steps, successes {sum(result.successes)}/"
        f"{result.episodes}; video: {result.video}; dataset: {result.dataset}"
    )
    return result


def main() -> None:
    init_logging()
    register_third_party_plugins()
    run_cli(teleop)


if __name__ == "__main__":
    main()
