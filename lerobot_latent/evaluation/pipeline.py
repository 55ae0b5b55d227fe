"""The reproduction pipeline: record each task once, train every (task, model) for a group of seeds at once
(one batched ensemble, `training/ensemble.py`) in parallel worker processes, evaluate each seed's model
where it was trained, and aggregate over seeds."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, fields
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE
from tqdm import tqdm

from lerobot_latent.evaluation import metrics
from lerobot_latent.evaluation.evaluate import EvalSettings, ensemble_controllability, evaluate_model
from lerobot_latent.evaluation.joystick import reachable_fraction, zero_input_measures
from lerobot_latent.evaluation.tasks import TASKS
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.runtime.decoder import LatentDecoder
from lerobot_latent.training.data import episode_indices, load_columns, split_by_episode
from lerobot_latent.training.ensemble import train_latent_ensemble
from lerobot_latent.training.trainer import TrainResult, train_latent_policy

#: Metrics normalized by the PCA model trained on the same split (same seed).
RELATIVE = {"recon_rel_pca": "test_mse", "control_rel_pca": "control_error"}


#: The fields of `TrainSettings` that are `LatentActionConfig` fields, with its defaults.
POLICY_FIELDS = (
    "hidden_dim",
    "num_layers",
    "kl_weight",
    "proportional_weight",
    "zero_input_weight",
    "exact_zero_input",
)


@dataclass(frozen=True)
class TrainSettings:
    """Training budget and architecture, identical for every model and task (the architecture and loss
    fields are `LatentActionConfig`'s, `POLICY_FIELDS`)."""

    steps: int = 2500
    batch_size: int = 512
    hidden_dim: int = LatentActionConfig.hidden_dim
    num_layers: int = LatentActionConfig.num_layers
    kl_weight: float = LatentActionConfig.kl_weight
    proportional_weight: float = LatentActionConfig.proportional_weight
    zero_input_weight: float = LatentActionConfig.zero_input_weight
    exact_zero_input: bool = LatentActionConfig.exact_zero_input

    @classmethod
    def of(cls, settings: object) -> TrainSettings:
        """The settings of any object that has every field (e.g. `ReproduceConfig`)."""
        return cls(**{item.name: getattr(settings, item.name) for item in fields(cls)})

    def policy_config(self, model: str, latent_dim: int) -> LatentActionConfig:
        """The policy these settings train."""
        policy = {name: getattr(self, name) for name in POLICY_FIELDS}
        return LatentActionConfig(model=model, latent_dim=latent_dim, **policy)


@dataclass(frozen=True)
class Job:
    """The models of one (task, model type) for a group of seeds, trained together and evaluated one by one.

    `save_dir` receives seed 0's checkpoint if seed 0 is in `seeds`. `ensemble=False` trains the seeds one
    after the other with `train_latent_policy` (the same results in distribution, slower; for benchmarks).
    """

    task: str
    model: str
    seeds: tuple[int, ...]
    dataset_root: str
    train: TrainSettings
    evaluation: EvalSettings
    save_dir: str | None = None
    ensemble: bool = True


#: One seed's measured values: (task, model, seed, metric → value).
Measured = tuple[str, str, int, dict[str, float]]


def dataset_root(output_dir: Path, task: str) -> Path:
    return output_dir / "datasets" / task


def episodes_for(task: str, num_pairs: int) -> int:
    """Whole episodes recorded for `task` to hold about `num_pairs` state-action pairs (at least 2)."""
    return max(2, math.ceil(num_pairs / TASKS[task].env_config().episode_length))


def record_task(task: str, root: str, num_pairs: int, seed: int = 0) -> str:
    """Record `task` with about `num_pairs` state-action pairs (whole episodes) into `root`."""
    env_config = TASKS[task].env_config()
    num_episodes = episodes_for(task, num_pairs)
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


def train_job(job: Job, dataset: LeRobotDataset) -> list[TrainResult]:
    """Train the models of `job`, one per seed: as one ensemble, or one after the other."""
    config = job.train.policy_config(job.model, TASKS[job.task].latent_dim)
    steps, batch_size = job.train.steps, job.train.batch_size
    if job.ensemble:
        return train_latent_ensemble(config, dataset, list(job.seeds), steps, batch_size, progress=False)
    return [
        train_latent_policy(config, dataset, steps, batch_size, seed=seed, progress=False)
        for seed in job.seeds
    ]


def measure(
    job: Job,
    seed: int,
    result: TrainResult,
    dataset: LeRobotDataset,
    columns: dict,
    control_error: float | None = None,
) -> dict:
    """Every measure of one trained model on its own held-out test episodes (`control_error`: its
    controllability if already measured)."""
    task = TASKS[job.task]
    env_config = task.env_config()
    env = env_config.make_env().unwrapped
    decoder = make_decoder(result, env)
    episodes = episode_indices(dataset)
    _, test_index = split_by_episode(episodes, 0.1, seed)
    test = {key: value[test_index] for key, value in columns.items()}
    states = test[OBS_STATE].double().numpy()
    measured = evaluate_model(
        task,
        env,
        decoder,
        states,
        episodes[test_index.numpy()],
        env_config.episode_length,
        job.evaluation,
        control_error,
    )
    normalized = result.preprocessor(dict(test))
    measured.update(zero_input_measures(decoder, env, states, test[ACTION].double().numpy()))
    measured["reachable_fraction"] = reachable_fraction(
        result.policy, normalized[OBS_STATE], normalized[ACTION]
    )
    return {"test_mse": result.metrics["test_mse"], **measured}


def make_decoder(result: TrainResult, env) -> LatentDecoder:
    return LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)


def job_controllability(job: Job, results: list[TrainResult], dataset: LeRobotDataset, columns: dict) -> list:
    """The controllability of every seed's model of `job`, searched for all of them at once."""
    task = TASKS[job.task]
    env = task.env_config().make_env().unwrapped
    episodes = episode_indices(dataset)
    test_indices = [split_by_episode(episodes, 0.1, seed)[1] for seed in job.seeds]
    return ensemble_controllability(
        task,
        env,
        [make_decoder(result, env) for result in results],
        [columns[OBS_STATE][index] for index in test_indices],
        [episodes[index.numpy()] for index in test_indices],
        job.evaluation,
    )


def run_job(job: Job) -> list[Measured]:
    """Train the models of `job` and measure each on its own held-out test episodes (the controllability
    search of all seeds at once when `job.ensemble`)."""
    dataset = _dataset(job.dataset_root, job.task)
    columns = load_columns(dataset, [OBS_STATE, ACTION])
    results = train_job(job, dataset)
    control = job_controllability(job, results, dataset, columns) if job.ensemble else [None] * len(results)
    done = []
    for seed, result, control_error in zip(job.seeds, results, control, strict=True):
        done.append((job.task, job.model, seed, measure(job, seed, result, dataset, columns, control_error)))
        if seed == 0 and job.save_dir is not None:
            for part in (result.policy, result.preprocessor, result.postprocessor):
                part.save_pretrained(job.save_dir)
    return done


def run_jobs(jobs: list[Job], workers: int, log: Path | None = None) -> list[Measured]:
    """Run jobs in `workers` processes (in this process if `workers == 1`), with a progress bar (models).

    Each finished job's measures are appended to `log` (JSON lines: task, model, seed, measured) as they
    come in, so an interrupted run keeps what it measured.
    """
    bar = tqdm(total=sum(len(job.seeds) for job in jobs), desc="train + evaluate", unit="model")
    done = []

    def finished(job: Job, measured: list[Measured]) -> None:
        done.extend(measured)
        if log is not None:
            with log.open("a") as file:
                for task, model, seed, values in measured:
                    file.write(
                        json.dumps({"task": task, "model": model, "seed": seed, "measured": values}) + "\n"
                    )
        bar.update(len(job.seeds))

    if workers == 1:
        init_worker()
        for job in jobs:
            finished(job, run_job(job))
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=init_worker) as pool:
            futures = {pool.submit(run_job, job): job for job in jobs}
            for future in as_completed(futures):
                finished(futures[future], future.result())
    bar.close()
    return done


def aggregate(runs: list[Measured]) -> dict[str, dict[str, dict[str, dict]]]:
    """`task → model → metric → {mean, std, n}` over seeds; PCA-relative metrics use the PCA of the same
    seed (the same train/test split)."""
    by_key = {(task, model, seed): measured for task, model, seed, measured in runs}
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
