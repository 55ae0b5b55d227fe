"""Rolling out a task's demonstrator into a LeRobotDataset: features, frames and the episode loop."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from unittest import mock

import gymnasium as gym
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from lerobot_latent.foundations.task_contract import Demonstrator
from lerobot_latent.recording.card import write_card
from lerobot_latent.recording.commit import commit, read_commit
from lerobot_latent.recording.interrupt import StopFlag
from lerobot_latent.tasks.base import LatentTaskConfig

GOAL = "goal"
#: Spawn key of the DART noise's generator, `SeedSequence(reset seed, spawn_key=(DART_STREAM,))`: a stream
#: apart from the demonstrator's (`default_rng(seed)`) and from the task's own start noise.
DART_STREAM = 0xDA27


@dataclass(frozen=True)
class DartNoise:
    """DART-style noise injection (Laskey et al. 2017, "DART: Noise Injection for Robust Imitation
    Learning"): the env executes the demonstrator's action plus Gaussian noise on the velocity entries,
    clipped to the action space, while the frame records the demonstrator's own action, its correction
    from the state the noise led to.

    Attributes:
        sigma: Standard deviation of the noise, in the action's units (rad/s for joint velocities).
        entries: Indices of the action entries that are velocities (the others are executed as given).
    """

    sigma: float
    entries: tuple[int, ...]

    @staticmethod
    def check_sigma(sigma: float) -> None:
        """Refuse a `--dataset.dart_noise` that is no finite standard deviation >= 0."""
        if not (np.isfinite(sigma) and sigma >= 0):
            raise ValueError(
                f"--dataset.dart_noise must be a standard deviation >= 0, got {sigma}; 0 records without "
                "noise injection."
            )

    @classmethod
    def of(cls, env_cfg: LatentTaskConfig, sigma: float) -> DartNoise | None:
        """The noise of `--dataset.dart_noise=sigma` for a task (`None` for sigma 0), its velocity entries
        read from `LatentTaskConfig.action_velocity_of`; refuses a negative sigma or a task without any."""
        cls.check_sigma(sigma)
        if sigma == 0:
            return None
        velocity_of = env_cfg.action_velocity_of()
        entries = () if velocity_of is None else tuple(i for i, s in enumerate(velocity_of) if s is not None)
        if not entries:
            raise ValueError(
                f"--dataset.dart_noise needs action entries that are velocities; --env.type={env_cfg.type} "
                "declares none (LatentTaskConfig.action_velocity_of). Record it with --dataset.dart_noise=0."
            )
        return cls(float(sigma), entries)

    def generator(self, seed: int) -> np.random.Generator:
        """The episode's noise generator, from its reset seed."""
        return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(DART_STREAM,)))

    def executed(self, action: np.ndarray, rng: np.random.Generator, space: gym.spaces.Box) -> np.ndarray:
        """The action the env executes: `action` plus the noise on `entries`, clipped to `space`."""
        noisy = np.array(action, dtype=np.float64)
        noisy[list(self.entries)] += rng.normal(0.0, self.sigma, size=len(self.entries))
        return np.clip(noisy, space.low, space.high).astype(np.float32)


def dataset_features(
    env_cfg: LatentTaskConfig, env: gym.Env, demonstrator: Demonstrator, observation: dict
) -> dict[str, dict]:
    """LeRobot feature spec of a recording: state, optional environment state and camera, action and goal,
    with the entry names the task gives (`LatentTaskConfig.vector_features`, `Demonstrator.goal_feature`)
    and, next to LeRobot's `names`, each entry's `units` and the vector's `description`."""
    described = {**env_cfg.vector_features(env), GOAL: demonstrator.goal_feature()}
    present = [OBS_STATE, *([OBS_ENV_STATE] if "environment_state" in observation else []), ACTION, GOAL]
    features = {}
    for key in present:
        if key not in described:
            raise TypeError(f"The task {env_cfg.type} does not describe its {key} vector.")
        feature = described[key]
        features[key] = {
            "dtype": "float32",
            "shape": (len(feature.names),),
            "names": list(feature.names),
            "units": list(feature.units),
            "description": feature.description,
        }
    for key, observed in ((OBS_STATE, "agent_pos"), (OBS_ENV_STATE, "environment_state")):
        if key in features and features[key]["shape"] != observation[observed].shape:
            raise ValueError(
                f"The task {env_cfg.type} names {features[key]['shape'][0]} entries of {observed}, but its "
                f"env observes {observation[observed].shape[0]}: fix the env's `vector_features`."
            )
    for camera, image in observation.get("pixels", {}).items():
        features[f"{OBS_IMAGES}.{camera}"] = {
            "dtype": "video",
            "shape": image.shape,
            "names": ["height", "width", "channels"],
        }
    return features


def episode_frames(
    env, demonstrator: Demonstrator, seed: int, stop: StopFlag | None = None, dart: DartNoise | None = None
) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
    """Roll out one demonstration: yields `(frame, info)` per step, info after the step. Each frame's task
    string and goal are those of its own step (`Demonstrator.step_spec`). Ends at the episode's end, or
    early once `stop` is set. With `dart`, the env executes the noisy action and the frame keeps the
    demonstrator's (`DartNoise`)."""
    stop = threading.Event() if stop is None else stop
    observation, info = env.reset(seed=seed)
    episode_spec = demonstrator.reset(env, observation, info, np.random.default_rng(seed))
    noise = None if dart is None else dart.generator(seed)
    done = False
    while not done and not stop.is_set():
        action = np.asarray(demonstrator.act(observation), dtype=np.float32)
        spec = demonstrator.step_spec() or episode_spec
        frame = {
            OBS_STATE: observation["agent_pos"].astype(np.float32),
            ACTION: action,
            GOAL: np.asarray(spec.goal, dtype=np.float32),
            "task": spec.task,
        }
        if "environment_state" in observation:
            frame[OBS_ENV_STATE] = observation["environment_state"].astype(np.float32)
        for camera, image in observation.get("pixels", {}).items():
            frame[f"{OBS_IMAGES}.{camera}"] = image
        executed = action if dart is None else dart.executed(action, noise, env.action_space)
        observation, _, terminated, truncated, info = env.step(executed)
        done = terminated or truncated
        yield frame, info


def record_episode(
    env,
    demonstrator: Demonstrator,
    dataset: LeRobotDataset,
    seed: int,
    stop: StopFlag | None = None,
    dart: DartNoise | None = None,
) -> bool:
    """Roll out one demonstration into the dataset's episode buffer; return whether it ran to its end and
    succeeded (`info["is_success"]` at the last step). With `dart`, the executed actions carry DART noise
    and the recorded ones are the demonstrator's (`DartNoise`)."""
    stop = threading.Event() if stop is None else stop
    last_info: dict[str, Any] = {}
    for frame, info in episode_frames(env, demonstrator, seed, stop, dart):
        dataset.add_frame(frame)
        last_info = info
    return bool(last_info) and not stop.is_set() and bool(last_info.get("is_success", False))


def save_episode(dataset: LeRobotDataset) -> None:
    """`dataset.save_episode()`, skipping LeRobot's image embedding when the dataset has no image feature.

    LeRobot 0.4.4 embeds image bytes row by row (`datasets.Dataset.map`) on every save, which costs about
    as much as simulating the episode; without image features (videos are stored apart) it is a no-op.
    """
    if any(feature["dtype"] == "image" for feature in dataset.features.values()):
        dataset.save_episode()
        return
    with mock.patch("lerobot.datasets.lerobot_dataset.embed_images", lambda episode_dataset: episode_dataset):
        dataset.save_episode()


def attempt_seeds(base_seed: int, worker: int, num_workers: int) -> Iterator[int]:
    """Reset seeds of one worker's attempts: `base + worker`, `base + worker + K`, ... (disjoint across the
    K workers, and the same every run)."""
    seed = base_seed + worker
    while True:
        yield seed
        seed += num_workers


def create_dataset(
    env_cfg: LatentTaskConfig, features: dict[str, dict], repo_id: str, root: Path, video: bool
) -> LeRobotDataset:
    """An empty LeRobotDataset (v3.0) with the given features."""
    return LeRobotDataset.create(
        repo_id=repo_id,
        fps=env_cfg.fps,
        features=features,
        root=root,
        robot_type=env_cfg.robot_type,
        use_videos=video,
        streaming_encoding=video,
    )


def open_committed(
    env_cfg: LatentTaskConfig, features: dict[str, dict], repo_id: str, root: Path, video: bool
) -> LeRobotDataset:
    """The dataset of a repaired root (see `commit.repair`), ready to record more episodes; refuses one whose
    features, fps or robot differ from this recording's."""
    dataset = LeRobotDataset(repo_id, root=root, video_backend="pyav", streaming_encoding=video)
    recorded = {key: dataset.features.get(key) for key in features}
    differences = [
        f"{key}: recorded {_summary(recorded[key])}, now {_summary(feature)}"
        for key, feature in features.items()
        if recorded[key] is None or _summary(recorded[key]) != _summary(feature)
    ]
    if dataset.fps != env_cfg.fps:
        differences.append(f"fps: recorded {dataset.fps}, now {env_cfg.fps}")
    if dataset.meta.robot_type != env_cfg.robot_type:
        differences.append(f"robot_type: recorded {dataset.meta.robot_type}, now {env_cfg.robot_type}")
    if differences:
        raise ValueError(
            f"--resume=true: the dataset at {root} was recorded with other settings ("
            + "; ".join(differences)
            + "). Resume with the same --env and --dataset flags as the first run, or record a new root."
        )
    return dataset


def _summary(feature: dict | None) -> tuple | None:
    if feature is None:
        return None
    return feature["dtype"], tuple(feature["shape"]), list(feature["names"] or [])


def record_shard(
    env_cfg: LatentTaskConfig,
    repo_id: str,
    root: Path,
    num_episodes: int,
    max_attempts: int,
    seeds: Iterator[int],
    video: bool,
    stop: StopFlag,
    on_attempt: Callable[[bool], None],
    recorder: dict[str, int] | None = None,
    dart: DartNoise | None = None,
) -> tuple[int, int]:
    """Record successful episodes into the dataset at `root` until it holds `num_episodes`.

    A new root is created; a root that holds a commit record (`commit.py`, repaired beforehand) is
    continued, skipping the seeds of the attempts it already made. Every saved episode is committed at once,
    so a hard kill loses at most the episode in progress. Stops early after `max_attempts` attempts in all
    or once `stop` is set; the dataset is finalized in every case. `on_attempt(success)` is called after
    each full attempt; `recorder` (the settings the seeds depend on) is stored in the commit record;
    `dart` injects DART noise (`DartNoise`). Returns `(episodes in the dataset, attempts in all)`.
    """
    recorder = recorder or {}
    env = env_cfg.make_env()
    demonstrator = env_cfg.make_demonstrator()
    observation, _ = env.reset(seed=0)
    features = dataset_features(env_cfg, env, demonstrator, observation)
    previous = read_commit(root) if root.exists() else None
    if previous is None:
        dataset = create_dataset(env_cfg, features, repo_id, root, video)
        attempts = 0
        write_card(dataset.meta, env_cfg.type)
        commit(dataset, attempts, recorder)
    else:
        dataset = open_committed(env_cfg, features, repo_id, root, video)
        attempts = previous["attempts"]
        for _ in range(attempts):
            next(seeds)
    try:
        while dataset.num_episodes < num_episodes and attempts < max_attempts and not stop.is_set():
            success = record_episode(env, demonstrator, dataset, next(seeds), stop, dart)
            if stop.is_set():
                dataset.clear_episode_buffer()
                break
            attempts += 1
            if success:
                save_episode(dataset)
                commit(dataset, attempts, recorder)
            else:
                dataset.clear_episode_buffer()
            on_attempt(success)
    finally:
        dataset.finalize()
        env.close()
    return dataset.num_episodes, attempts
