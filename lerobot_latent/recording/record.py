"""`lerobot-latent-record`: run a task's scripted demonstrator and write a LeRobotDataset (v3.0).

Example:
    lerobot-latent-record --env.type=planar_sine --dataset.repo_id=local/planar_sine --dataset.root=DIR

Flags mirror `lerobot-record`: `--dataset.repo_id`, `--dataset.root`, `--dataset.num_episodes`,
`--dataset.fps`, `--dataset.push_to_hub`. Recording is deterministic for a given `--seed`: episode `i` is
reset with seed `seed + i`. Only episodes the env reports as successful are kept.
"""

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import datasets
import numpy as np
from lerobot.configs import parser
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, HF_LEROBOT_HOME, OBS_ENV_STATE, OBS_STATE
from tqdm import tqdm

import lerobot_latent.tasks  # noqa: F401  (registers every --env.type)
from lerobot_latent.tasks.base import Demonstrator, LatentTaskConfig

GOAL = "goal"


@dataclass
class DatasetRecordConfig:
    """Where and how much to record.

    Args:
        repo_id: Dataset id, `<user>/<name>` (e.g. `local/planar_sine`).
        root: Local folder of the dataset. Defaults to `$HF_LEROBOT_HOME/<repo_id>`. Must not exist yet.
        num_episodes: Successful episodes to record. Defaults to the task's `num_episodes`.
        fps: Control rate. Defaults to the task's `fps`; for the planar tasks it sets dt = 1/fps.
        push_to_hub: Push the finished dataset to the Hugging Face Hub.
        private: Create the Hub repository as private.
    """

    repo_id: str = "local/latent_task"
    root: str | None = None
    num_episodes: int | None = None
    fps: int | None = None
    push_to_hub: bool = False
    private: bool = False


@dataclass
class RecordConfig:
    """`lerobot-latent-record` configuration.

    Args:
        env: The task (`--env.type=planar_sine`, ...).
        dataset: Output dataset options.
        seed: Base seed; episode `i` uses `seed + i`.
        max_attempts_factor: Give up after `factor × num_episodes` attempts (failed episodes are dropped).
    """

    env: EnvConfig = field(default_factory=lambda: EnvConfig.get_choice_class("planar_sine")())
    dataset: DatasetRecordConfig = field(default_factory=DatasetRecordConfig)
    seed: int = 0
    max_attempts_factor: float = 2.0


def latent_task_names() -> list[str]:
    """The `--env.type` names that have a scripted demonstrator."""
    return sorted(
        name
        for name in EnvConfig.get_known_choices()
        if issubclass(EnvConfig.get_choice_class(name), LatentTaskConfig)
    )


def dataset_features(env_cfg: LatentTaskConfig, demonstrator: Demonstrator, observation: dict) -> dict:
    """LeRobot feature spec of a recording: state, optional environment state, action and goal."""

    def vector(dim: int, names: list[str]) -> dict[str, Any]:
        return {"dtype": "float32", "shape": (dim,), "names": names}

    state_dim = observation["agent_pos"].shape[0]
    action_dim = env_cfg.features[ACTION].shape[0]
    features = {
        OBS_STATE: vector(state_dim, [f"q{i}" for i in range(state_dim)]),
        ACTION: vector(action_dim, [f"a{i}" for i in range(action_dim)]),
        GOAL: vector(len(demonstrator.goal_names), list(demonstrator.goal_names)),
    }
    if "environment_state" in observation:
        env_dim = observation["environment_state"].shape[0]
        features[OBS_ENV_STATE] = vector(env_dim, [f"e{i}" for i in range(env_dim)])
    return features


def resolve_root(dataset_cfg: DatasetRecordConfig) -> Path:
    """The dataset folder; refuses to touch one that already exists."""
    root = Path(dataset_cfg.root) if dataset_cfg.root else HF_LEROBOT_HOME / dataset_cfg.repo_id
    if root.exists():
        raise FileExistsError(
            f"Dataset root '{root}' already exists; recording never overwrites. "
            "Pass a new --dataset.root, or delete the folder first."
        )
    return root


def validate_config(cfg: RecordConfig) -> LatentTaskConfig:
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
    return cfg.env


def record_dataset(cfg: RecordConfig) -> LeRobotDataset:
    """Record `num_episodes` successful demonstrations and return the finalized dataset."""
    env_cfg = validate_config(cfg)
    root = resolve_root(cfg.dataset)
    num_episodes = cfg.dataset.num_episodes or env_cfg.num_episodes
    env = env_cfg.make_env()
    demonstrator = env_cfg.make_demonstrator()

    observation, _ = env.reset(seed=cfg.seed)
    dataset = LeRobotDataset.create(
        repo_id=cfg.dataset.repo_id,
        fps=env_cfg.fps,
        features=dataset_features(env_cfg, demonstrator, observation),
        root=root,
        robot_type=env_cfg.robot_type,
        use_videos=False,
    )
    attempts, max_attempts = 0, int(np.ceil(cfg.max_attempts_factor * num_episodes))
    progress = tqdm(total=num_episodes, desc=f"record {env_cfg.type}", unit="episode")
    try:
        while dataset.num_episodes < num_episodes:
            if attempts >= max_attempts:
                raise RuntimeError(
                    f"Only {dataset.num_episodes} of {attempts} demonstrations succeeded; "
                    f"stopping before {num_episodes}. Check the task parameters."
                )
            success = record_episode(env, demonstrator, dataset, seed=cfg.seed + attempts)
            attempts += 1
            if success:
                dataset.save_episode()
                progress.update(1)
            else:
                dataset.clear_episode_buffer()
            progress.set_postfix(success_rate=f"{dataset.num_episodes / attempts:.0%}")
    finally:
        progress.close()
        dataset.finalize()
        env.close()
    logging.info(
        "Recorded %d episodes (%d frames) into %s; demonstrator success rate %.1f%% (%d attempts).",
        dataset.num_episodes,
        dataset.num_frames,
        root,
        100 * dataset.num_episodes / max(attempts, 1),
        attempts,
    )
    print(
        f"Recorded {dataset.num_episodes} episodes, {dataset.num_frames} frames, into {root} "
        f"(demonstrator success rate {dataset.num_episodes / max(attempts, 1):.1%})."
    )
    return dataset


def record_episode(env, demonstrator: Demonstrator, dataset: LeRobotDataset, seed: int) -> bool:
    """Roll out one demonstration into the dataset's episode buffer; return whether it succeeded."""
    observation, info = env.reset(seed=seed)
    spec = demonstrator.reset(env, observation, info, np.random.default_rng(seed))
    done = False
    while not done:
        action = np.asarray(demonstrator.act(observation), dtype=np.float32)
        frame = {
            OBS_STATE: observation["agent_pos"].astype(np.float32),
            ACTION: action,
            GOAL: spec.goal.astype(np.float32),
            "task": spec.task,
        }
        if "environment_state" in observation:
            frame[OBS_ENV_STATE] = observation["environment_state"].astype(np.float32)
        dataset.add_frame(frame)
        observation, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return bool(info.get("is_success", False))


def push_dataset(dataset: LeRobotDataset, private: bool) -> None:
    """Push to the Hub; on failure the local dataset stays and the message says how to retry."""
    try:
        dataset.push_to_hub(private=private)
    except Exception as error:  # network, auth or Hub errors all leave the local copy intact
        print(
            f"Could not push {dataset.repo_id} to the Hub ({type(error).__name__}: {error}). "
            f"The dataset is saved in {dataset.root}; push it later with:\n"
            f'  python -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; '
            f"LeRobotDataset('{dataset.repo_id}', root='{dataset.root}').push_to_hub()\""
        )


@parser.wrap()
def record(cfg: RecordConfig) -> LeRobotDataset:
    dataset = record_dataset(cfg)
    if cfg.dataset.push_to_hub:
        push_dataset(dataset, cfg.dataset.private)
    return dataset


def main() -> None:
    logging.basicConfig(level=logging.INFO)
    datasets.disable_progress_bars()  # keep our one tqdm bar readable
    record()


if __name__ == "__main__":
    main()
