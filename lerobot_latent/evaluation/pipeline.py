"""The reproduction pipeline: record each task once, train every (task, model, seed) in parallel worker
processes, evaluate each model where it was trained, and aggregate over seeds."""

from __future__ import annotations

import math
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE
from tqdm import tqdm

from lerobot_latent.evaluation import metrics
from lerobot_latent.evaluation.decoder import LatentDecoder
from lerobot_latent.evaluation.evaluate import EvalSettings, evaluate_model
from lerobot_latent.evaluation.joystick import reachable_fraction, zero_input_measures
from lerobot_latent.evaluation.tasks import TASKS
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.training.data import episode_indices, load_columns, split_by_episode
from lerobot_latent.training.trainer import train_latent_policy

#: Metrics normalized by the PCA model trained on the same split (same seed).
RELATIVE = {"recon_rel_pca": "test_mse", "control_rel_pca": "control_error"}


@dataclass(frozen=True)
class TrainSettings:
    """Training budget and architecture, identical for every model and task."""

    steps: int = 2500
    batch_size: int = 512
    hidden_dim: int = 30
    num_layers: int = 3
    kl_weight: float = 0.01


@dataclass(frozen=True)
class Job:
    """One model to train and evaluate."""

    task: str
    model: str
    seed: int
    dataset_root: str
    train: TrainSettings
    evaluation: EvalSettings
    save_dir: str | None = None


def dataset_root(output_dir: Path, task: str) -> Path:
    return output_dir / "datasets" / task


def record_task(task: str, root: str, num_pairs: int, seed: int = 0) -> str:
    """Record `task` with about `num_pairs` state-action pairs (whole episodes) into `root`."""
    env_config = TASKS[task].env_config()
    num_episodes = max(2, math.ceil(num_pairs / env_config.episode_length))
    record_dataset(
        RecordConfig(
            env=env_config,
            dataset=DatasetRecordConfig(repo_id=f"local/{task}", root=root, num_episodes=num_episodes),
            seed=seed,
        )
    )
    return task


def record_tasks(tasks: list[str], output_dir: Path, num_pairs: int, workers: int) -> None:
    """Record every task's dataset once (in parallel), under `output_dir/datasets/<task>`."""
    roots = [str(dataset_root(output_dir, task)) for task in tasks]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(record_task, tasks, roots, [num_pairs] * len(tasks)))


def init_worker() -> None:
    """One torch thread per worker: the runs themselves are what is parallel."""
    torch.set_num_threads(1)


_DATASETS: dict[str, LeRobotDataset] = {}


def _dataset(root: str, task: str) -> LeRobotDataset:
    if root not in _DATASETS:
        _DATASETS[root] = LeRobotDataset(f"local/{task}", root=root)
    return _DATASETS[root]


def run_job(job: Job) -> tuple[Job, dict[str, float]]:
    """Train one model and measure it on its own held-out test episodes."""
    task = TASKS[job.task]
    dataset = _dataset(job.dataset_root, job.task)
    config = LatentActionConfig(
        model=job.model,
        latent_dim=task.latent_dim,
        hidden_dim=job.train.hidden_dim,
        num_layers=job.train.num_layers,
        kl_weight=job.train.kl_weight,
    )
    result = train_latent_policy(
        config, dataset, steps=job.train.steps, batch_size=job.train.batch_size, seed=job.seed, progress=False
    )
    env_config = task.env_config()
    env = env_config.make_env().unwrapped
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    episodes = episode_indices(dataset)
    _, test_index = split_by_episode(episodes, 0.1, job.seed)
    test = {key: value[test_index] for key, value in load_columns(dataset, [OBS_STATE, ACTION]).items()}
    states = test[OBS_STATE].double().numpy()
    measured = evaluate_model(
        task, env, decoder, states, episodes[test_index.numpy()], env_config.episode_length, job.evaluation
    )
    normalized = result.preprocessor(dict(test))
    measured.update(zero_input_measures(decoder, env, states, test[ACTION].double().numpy()))
    measured["reachable_fraction"] = reachable_fraction(
        result.policy, normalized[OBS_STATE], normalized[ACTION]
    )
    if job.save_dir is not None:
        for part in (result.policy, result.preprocessor, result.postprocessor):
            part.save_pretrained(job.save_dir)
    return job, {"test_mse": result.metrics["test_mse"], **measured}


def run_jobs(jobs: list[Job], workers: int) -> list[tuple[Job, dict[str, float]]]:
    """Run jobs in `workers` processes (in this process if `workers == 1`), with a progress bar."""
    bar = tqdm(total=len(jobs), desc="train + evaluate", unit="model")
    done = []
    if workers == 1:
        init_worker()
        for job in jobs:
            done.append(run_job(job))
            bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=init_worker) as pool:
            for future in as_completed([pool.submit(run_job, job) for job in jobs]):
                done.append(future.result())
                bar.update(1)
    bar.close()
    return done


def aggregate(runs: list[tuple[Job, dict[str, float]]]) -> dict[str, dict[str, dict[str, dict]]]:
    """`task → model → metric → {mean, std, n}` over seeds; PCA-relative metrics use the PCA of the same
    seed (the same train/test split)."""
    by_key = {(job.task, job.model, job.seed): measured for job, measured in runs}
    values: dict[str, dict[str, dict[str, list[float]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(list))
    )
    for (task, model, seed), measured in sorted(by_key.items()):
        pca = by_key.get((task, "pca", seed))
        if pca is None:
            raise ValueError(
                f"PCA-relative metrics need the 'pca' model; it is missing for {task} seed {seed}."
            )
        for name, source in RELATIVE.items():
            values[task][model][name].append(measured[source] / pca[source])
        for name, value in measured.items():
            if name not in RELATIVE.values():
                values[task][model][name].append(value)
    return {
        task: {
            model: {name: metrics.summarize(v) for name, v in named.items()}
            for model, named in models.items()
        }
        for task, models in values.items()
    }
