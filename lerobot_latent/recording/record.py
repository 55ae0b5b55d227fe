"""`lerobot-latent-record`: run a task's scripted demonstrator and write a LeRobotDataset (v3.0).

Example:
    lerobot-latent-record --env.type=planar_sine --dataset.repo_id=local/planar_sine --dataset.root=DIR
    lerobot-latent-record --env.type=robosuite_pour --dataset.repo_id=local/pour --num_workers=2 \
        --dataset.video=true

Flags mirror `lerobot-record`: `--dataset.repo_id`, `--dataset.root`, `--dataset.num_episodes`,
`--dataset.fps`, `--dataset.video`, `--dataset.push_to_hub`. Recording is deterministic for a given
`--seed` and `--num_workers`: worker `w` of K resets its attempts with the seeds `seed + w + j·K`. Only
episodes the env reports as successful are kept. Ctrl-C (or SIGTERM) stops after the current step and
leaves a finalized dataset with every episode saved so far; every saved episode is committed at once, so
even a hard kill loses at most the episode in progress, and `--resume=true` continues the recording.
"""

import dataclasses
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path

import datasets
import numpy as np
from lerobot.configs import parser
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import HF_LEROBOT_HOME
from tqdm import tqdm

import lerobot_latent.tasks  # noqa: F401  (registers every --env.type of lerobot-latent)
from lerobot_latent.foundations.cli import DiskFullError, OutputExistsError, is_disk_full, run_cli
from lerobot_latent.recording.card import write_card
from lerobot_latent.recording.commit import remove_recording, repair
from lerobot_latent.recording.episodes import (
    GOAL,
    DartNoise,
    attempt_seeds,
    dataset_features,
    record_episode,
    record_shard,
)
from lerobot_latent.recording.hub import push_dataset
from lerobot_latent.recording.interrupt import stop_on_signals
from lerobot_latent.recording.lock import root_lock
from lerobot_latent.recording.parallel import (
    CONTEXT,
    record_parallel,
    recorder_of,
    resume_shards,
    shards_dir,
)
from lerobot_latent.tasks.base import LatentTaskConfig

__all__ = [
    "GOAL",
    "DatasetRecordConfig",
    "RecordConfig",
    "dataset_features",
    "record_dataset",
    "record_episode",
]

#: Camera recorded by `--dataset.video=true`.
VIDEO_CAMERA = "agentview"


class RecordingStopped(RuntimeError):
    """A recording stopped (Ctrl-C or SIGTERM) before its first episode was saved."""


@dataclass
class DatasetRecordConfig:
    """Where and how much to record.

    Args:
        repo_id: Dataset id, `<user>/<name>` (e.g. `local/planar_sine`).
        root: Local folder of the dataset. Defaults to `$HF_LEROBOT_HOME/<repo_id>`. Must not exist yet,
            unless `--resume=true`.
        num_episodes: Successful episodes the dataset should hold. Defaults to the task's `num_episodes`.
            With `--resume=true` it is the total, counting the episodes already recorded.
        fps: Control rate. Defaults to the task's `fps`; it sets the simulation's control period.
        video: Also record the agentview camera as `observation.images.agentview`, through LeRobot's video
            encoding (robosuite tasks only).
        dart_noise: DART-style noise injection (Laskey et al. 2017): standard deviation of the Gaussian
            noise added to the velocity entries of every executed action (rad/s for joint velocities; the
            task's `action_velocity_of` names them), drawn per episode from its reset seed and clipped to
            the action space. The recorded action is the demonstrator's own, its correction from where the
            noise led. 0 (the default): the demonstrator's actions are executed as recorded.
        push_to_hub: Push the finished dataset, with a dataset card, to the Hugging Face Hub.
        private: Create the Hub repository as private.
    """

    repo_id: str = "local/latent_task"
    root: str | None = None
    num_episodes: int | None = None
    fps: int | None = None
    video: bool = False
    dart_noise: float = 0.0
    push_to_hub: bool = False
    private: bool = False

    def __post_init__(self):
        DartNoise.check_sigma(self.dart_noise)


@dataclass
class RecordConfig:
    """`lerobot-latent-record` configuration.

    Args:
        env: The task (`--env.type=planar_sine`, `--env.type=robosuite_feed`, ...).
        dataset: Output dataset options.
        seed: Base seed of the episodes' resets.
        num_workers: Processes recording shards in parallel, merged at the end with LeRobot's
            `aggregate_datasets`.
        max_attempts_factor: Give up after `factor × num_episodes` attempts (failed episodes are dropped).
        resume: Continue an interrupted recording (Ctrl-C, crash or kill) into the existing root: repair it
            back to its last saved episode, then record the missing episodes with the seeds an
            uninterrupted run would have used. Use the same flags as the first run.
    """

    env: EnvConfig = field(default_factory=lambda: EnvConfig.get_choice_class("planar_sine")())
    dataset: DatasetRecordConfig = field(default_factory=DatasetRecordConfig)
    seed: int = 0
    num_workers: int = 1
    max_attempts_factor: float = 2.0
    resume: bool = False


def latent_task_names() -> list[str]:
    """The `--env.type` names that have a scripted demonstrator."""
    return sorted(
        name
        for name in EnvConfig.get_known_choices()
        if issubclass(EnvConfig.get_choice_class(name), LatentTaskConfig)
    )


def dataset_root(dataset_cfg: DatasetRecordConfig) -> Path:
    """The dataset folder: `--dataset.root`, else `$HF_LEROBOT_HOME/<repo_id>`."""
    return Path(dataset_cfg.root) if dataset_cfg.root else HF_LEROBOT_HOME / dataset_cfg.repo_id


def resolve_root(dataset_cfg: DatasetRecordConfig, resume: bool) -> Path:
    """The dataset folder; without `resume`, refuses one that already exists (or an interrupted parallel
    recording's shards)."""
    root = dataset_root(dataset_cfg)
    if resume:
        return root
    for taken in (root, shards_dir(root)):
        if taken.exists():
            raise OutputExistsError(
                f"'{taken}' already exists; recording never overwrites. To continue an interrupted "
                "recording into it, rerun the same command with --resume=true; otherwise pass a new "
                "--dataset.root, or delete the folder first."
            )
    return root


def resume_root(root: Path, recorder: dict[str, int]) -> int:
    """Repair an interrupted single-process recording (`commit.repair`) and return its episodes; a root
    without a saved episode is removed (`commit.remove_recording`), so that recording starts afresh."""
    if not root.exists():
        return 0
    if not root.is_dir():
        raise NotADirectoryError(f"--dataset.root={root} is a file, not a dataset folder.")
    state = repair(root)
    if state.recorder != recorder:
        raise ValueError(
            f"--resume=true: {root} was recorded with {state.recorder}, not {recorder}; resume with the "
            "same --seed and --num_workers as the first run."
        )
    if state.episodes == 0:
        remove_recording(root)
    return state.episodes


def validate_config(cfg: RecordConfig) -> LatentTaskConfig:
    """Check the flags and return the task config they describe (with the camera on for video)."""
    if not isinstance(cfg.env, LatentTaskConfig):
        raise ValueError(
            f"--env.type={cfg.env.type} has no scripted demonstrator. Choose one of: {latent_task_names()}."
        )
    if cfg.dataset.fps is not None:
        if cfg.dataset.fps <= 0:
            raise ValueError(f"--dataset.fps must be positive, got {cfg.dataset.fps}.")
        cfg.env.fps = cfg.dataset.fps
    if cfg.dataset.num_episodes is not None and cfg.dataset.num_episodes <= 0:
        raise ValueError(f"--dataset.num_episodes must be positive, got {cfg.dataset.num_episodes}.")
    if cfg.num_workers < 1:
        raise ValueError(f"--num_workers must be at least 1, got {cfg.num_workers}.")
    DartNoise.of(cfg.env, cfg.dataset.dart_noise)
    if cfg.dataset.video:
        if not hasattr(cfg.env, "camera_name"):
            camera_tasks = [
                n for n in latent_task_names() if hasattr(EnvConfig.get_choice_class(n), "camera_name")
            ]
            raise ValueError(
                f"--dataset.video=true needs a task with a camera; --env.type={cfg.env.type} has none. "
                f"Use one of {camera_tasks}, or drop --dataset.video."
            )
        cfg.env = dataclasses.replace(cfg.env, camera_name=cfg.env.camera_name or VIDEO_CAMERA)
    return cfg.env


def record_dataset(cfg: RecordConfig) -> LeRobotDataset | None:
    """Record `num_episodes` successful demonstrations and return the finalized dataset (`None` when a
    parallel recording was interrupted: its saved episodes stay in the shards for `--resume=true`).

    Raises `RuntimeError` if the demonstrator fails too often to reach `num_episodes` within
    `max_attempts_factor × num_episodes` attempts (the episodes recorded until then stay on disk);
    `DiskFullError` if the disk fills up (the saved episodes stay committed); `RootLockedError` if
    another recorder is recording into the same root (`lock.root_lock`).
    """
    env_cfg = validate_config(cfg)
    root = dataset_root(cfg.dataset)
    with root_lock(root):
        try:
            return _record_locked(cfg, env_cfg)
        except Exception as error:
            if not is_disk_full(error):
                raise
            raise DiskFullError(
                f"No space left on device while recording into {root}: every episode saved before is "
                "committed and kept. Free some space, then rerun the same command with --resume=true."
            ) from error


def _record_locked(cfg: RecordConfig, env_cfg: LatentTaskConfig) -> LeRobotDataset | None:
    dart = DartNoise.of(env_cfg, cfg.dataset.dart_noise)
    root = resolve_root(cfg.dataset, cfg.resume)
    num_episodes = cfg.dataset.num_episodes or env_cfg.num_episodes
    max_attempts = int(np.ceil(cfg.max_attempts_factor * num_episodes))
    recorder = recorder_of(cfg.seed, cfg.num_workers, 0)
    if cfg.num_workers == 1:
        previous = resume_root(root, recorder) if cfg.resume else 0
    else:
        previous = resume_shards(root, cfg.seed, cfg.num_workers, num_episodes) if cfg.resume else 0
    progress = tqdm(total=num_episodes, initial=previous, desc=f"record {env_cfg.type}", unit="episode")
    outcomes: list[bool] = []

    def on_attempt(success: bool) -> None:
        outcomes.append(success)
        progress.update(int(success))
        progress.set_postfix(success_rate=f"{np.mean(outcomes):.0%}")

    stop = CONTEXT.Event() if cfg.num_workers > 1 else threading.Event()
    try:
        with stop_on_signals(stop):
            if cfg.num_workers == 1:
                saved, attempts = record_shard(
                    env_cfg,
                    cfg.dataset.repo_id,
                    root,
                    num_episodes,
                    max_attempts,
                    attempt_seeds(cfg.seed, 0, 1),
                    cfg.dataset.video,
                    stop,
                    on_attempt,
                    recorder,
                    dart,
                )
            else:
                saved, attempts = record_parallel(
                    env_cfg,
                    cfg.dataset.repo_id,
                    root,
                    num_episodes,
                    max_attempts,
                    cfg.seed,
                    cfg.num_workers,
                    cfg.dataset.video,
                    stop,
                    on_attempt,
                    cfg.resume,
                    dart,
                )
    finally:
        progress.close()
    rate = saved / max(attempts, 1)
    interrupted = " (interrupted)" if stop.is_set() else ""
    resumed = f", {previous} of them before resuming" if previous else ""
    print(
        f"Recorded {saved} episodes into {root}{interrupted}{resumed}; demonstrator success rate "
        f"{rate:.1%} ({saved}/{attempts} attempts)."
    )
    if stop.is_set() and saved < num_episodes:
        print("Continue this recording with the same command and --resume=true.")
    if not root.exists():  # an interrupted parallel recording: its episodes wait in the shards
        return None
    if saved < num_episodes and not stop.is_set():
        raise RuntimeError(
            f"Only {saved} of {attempts} demonstrations succeeded; stopping before {num_episodes}. "
            f"The {saved} episodes are saved in {root}. Check the task parameters."
        )
    if saved == 0:
        raise RecordingStopped(f"Stopped before the first episode was saved; {root} holds no episodes.")
    dataset = LeRobotDataset(cfg.dataset.repo_id, root=root, video_backend="pyav")
    write_card(dataset.meta, env_cfg.type)
    return dataset


@parser.wrap()
def record(cfg: RecordConfig) -> LeRobotDataset | None:
    dataset = record_dataset(cfg)
    if dataset is not None and cfg.dataset.push_to_hub:
        push_dataset(dataset, cfg.env, cfg.dataset.private)
    return dataset


def main() -> None:
    logging.basicConfig(level=logging.INFO)
    datasets.disable_progress_bars()  # keep our one tqdm bar readable
    run_cli(record)


if __name__ == "__main__":
    main()
