"""Training the latent_action policy on in-memory tensors, with the same loss as under lerobot-train.

LeRobot's DataLoader delivers about 20 batches/s of small vectors here; the paper trains tiny MLPs for
~15k steps, so this path loads the dataset once, normalizes it with the policy's own preprocessor and
samples minibatches by indexing tensors.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import dataset_to_policy_features
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor
from tqdm import tqdm

from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.latent_action.modeling_latent_action import (
    gripper_affine,
    normalized_zero_action,
)
from lerobot_latent.policies.latent_action.processor_latent_action import unnormalize_action
from lerobot_latent.policies.latent_action.relabel import episode_windows
from lerobot_latent.training.data import finite_columns, split_by_episode
from lerobot_latent.training.pca import fit_pca


@dataclass
class TrainResult:
    """A trained policy, its processors and the metrics of `train_metrics.json`."""

    policy: LatentActionPolicy
    preprocessor: PolicyProcessorPipeline
    postprocessor: PolicyProcessorPipeline
    metrics: dict = field(default_factory=dict)


def check_checkpoint_features(config: LatentActionConfig, dataset: LeRobotDataset) -> None:
    """Refuse to continue a checkpoint whose feature shapes differ from the dataset's."""
    dataset_features = dataset_to_policy_features(dataset.meta.features)
    saved = {**(config.input_features or {}), **(config.output_features or {})}
    for key in [*config.condition_keys, ACTION]:
        if key in saved and key in dataset_features and saved[key].shape != dataset_features[key].shape:
            raise ValueError(
                f"Checkpoint feature '{key}' has shape {tuple(saved[key].shape)}, but dataset "
                f"'{dataset.repo_id}' has {tuple(dataset_features[key].shape)}. Train a new policy "
                "(--policy.type=latent_action) for this dataset instead of --policy.path."
            )


@torch.no_grad()
def reconstruction_mse(
    policy: LatentActionPolicy, normalized: dict[str, Tensor], raw_action: Tensor, postprocessor
) -> float:
    """Mean squared reconstruction error, in action units, of (normalized) state-action pairs."""
    policy.eval()
    reconstruction = unnormalize_action(postprocessor, policy.reconstruct(normalized))
    return float(torch.mean((reconstruction - raw_action) ** 2))


def build_optimizer(config: LatentActionConfig, params) -> torch.optim.Adam:
    """The config's Adam preset, run by PyTorch's fused kernel: the same update rule in one kernel per
    parameter instead of a dozen small operations (LeRobot's `AdamConfig.build` has no such option)."""
    preset = config.get_optimizer_preset()
    return torch.optim.Adam(
        params, lr=preset.lr, betas=preset.betas, eps=preset.eps, weight_decay=preset.weight_decay, fused=True
    )


def fit(
    policy: LatentActionPolicy, batch: dict[str, Tensor], steps: int, batch_size: int, progress: bool = True
) -> None:
    """Minimize the policy's loss with its optimizer and scheduler presets (Adam, lr 1e-2, cosine)."""
    optimizer = build_optimizer(policy.config, policy.get_optim_params())
    scheduler = policy.config.get_scheduler_preset().build(optimizer, steps)
    n = next(iter(batch.values())).shape[0]
    policy.train()
    bar = tqdm(range(steps), desc=f"train {policy.config.model}", unit="step", disable=not progress)
    for step in bar:
        index = torch.randint(n, (batch_size,))
        loss, _ = policy.forward({key: value[index] for key, value in batch.items()})
        if not math.isfinite(loss.item()):
            raise FloatingPointError(
                f"The {policy.config.model} loss is {loss.item()} at step {step}; nothing is saved. "
                "Lower --policy.optimizer_lr, or check the dataset for extreme values."
            )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        if step % 500 == 0 or step == steps - 1:
            bar.set_postfix(loss=f"{loss.item():.4f}")
    policy.eval()


def check_batch_size(config: LatentActionConfig, batch_size: int, n_train: int) -> None:
    """Refuse a batch whose training step cannot fit in the free memory (instead of being killed)."""
    floats_per_row = 4 * (
        config.condition_dim + config.action_dim + 2 * config.num_layers * config.hidden_dim
    )
    needed = batch_size * (4 * floats_per_row + 8)  # float32 activations and gradients, int64 index
    free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    if needed > free:
        raise ValueError(
            f"--batch_size {batch_size} exceeds what one training step can hold in memory (about "
            f"{needed / 1e9:.3g} GB, {free / 1e9:.3g} GB free). The training split has {n_train} frames; "
            f"use a batch of at most that (the default is 256)."
        )


@dataclass
class TrainingRun:
    """One policy ready to train: built and seeded, its processors, and its normalized train/test splits."""

    policy: LatentActionPolicy
    preprocessor: PolicyProcessorPipeline
    postprocessor: PolicyProcessorPipeline
    raw: dict[str, Tensor]
    train_index: Tensor
    test_index: Tensor
    train: dict[str, Tensor]
    test: dict[str, Tensor]
    fit_batch: dict[str, Tensor]


def prepare_training(
    policy_cfg: LatentActionConfig,
    dataset: LeRobotDataset,
    seed: int,
    test_fraction: float = 0.1,
    drop_non_finite: bool = False,
) -> TrainingRun:
    """Seed torch with `seed`, build the policy and its processors, and split the dataset by episode."""
    if policy_cfg.pretrained_path:
        check_checkpoint_features(policy_cfg, dataset)
    torch.manual_seed(seed)
    policy: LatentActionPolicy = make_policy(policy_cfg, ds_meta=dataset.meta)
    policy.to("cpu")
    keys = list(dict.fromkeys([*policy.config.condition_keys, ACTION]))
    raw, episodes, stats = finite_columns(dataset, keys, drop_non_finite)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, dataset_stats=stats)
    # The statistics may differ from the dataset's (non-finite frames dropped): the zero command too.
    policy.model.zero_action.copy_(normalized_zero_action(policy.config, stats))
    if policy.config.gripper_action_index is not None:
        policy.model.gripper_affine.copy_(gripper_affine(policy.config, stats))

    normalized = preprocessor(dict(raw))
    normalized = {key: normalized[key] for key in raw}
    train_index, test_index = split_by_episode(episodes, test_fraction, seed)
    train = {key: value[train_index] for key, value in normalized.items()}
    test = {key: value[test_index] for key, value in normalized.items()}
    fit_batch = train
    if policy.guard_model is not None:
        # The familiar states are the ones the model trains on: the training split (lerobot-train: all).
        policy.guard_model.set_units(policy.config, stats)
        policy.fit_guard(raw[OBS_STATE][train_index].double().numpy(), episodes[train_index.numpy()])
    if policy.config.relabel_copies:
        # The same windows of frames around each state as lerobot-train's `delta_timestamps` deliver.
        policy.set_relabel_frame(stats, dataset.meta.fps)
        offsets = policy.config.observation_delta_indices
        windows = episode_windows(normalized[OBS_STATE], episodes, offsets)
        fit_batch = {**train, OBS_STATE: windows[train_index]}
    return TrainingRun(
        policy, preprocessor, postprocessor, raw, train_index, test_index, train, test, fit_batch
    )


def training_result(run: TrainingRun, steps: int, train_time: float) -> TrainResult:
    """The trained policy of `run` with its train and test MSE in action units."""
    raw_action = run.raw[ACTION]
    metrics = {
        "model": run.policy.config.model,
        "test_mse": reconstruction_mse(run.policy, run.test, raw_action[run.test_index], run.postprocessor),
        "train_mse": reconstruction_mse(
            run.policy, run.train, raw_action[run.train_index], run.postprocessor
        ),
        "steps": steps,
        "train_time_s": train_time,
        "n_train": len(run.train_index),
        "n_test": len(run.test_index),
    }
    return TrainResult(run.policy, run.preprocessor, run.postprocessor, metrics)


def train_latent_policy(
    policy_cfg: LatentActionConfig,
    dataset: LeRobotDataset,
    steps: int = 15_000,
    batch_size: int = 256,
    seed: int = 1000,
    test_fraction: float = 0.1,
    closed_form_pca: bool = True,
    progress: bool = True,
    drop_non_finite: bool = False,
) -> TrainResult:
    """Train on `dataset` held in memory; report train and test MSE in action units.

    The test split holds out whole episodes. `pca` is fitted by SVD when `closed_form_pca` (then `steps`
    is 0 in the metrics), otherwise trained by gradient descent like the other models. Frames with a
    non-finite value are refused, or dropped when `drop_non_finite` (see `finite_columns`).
    """
    run = prepare_training(policy_cfg, dataset, seed, test_fraction, drop_non_finite)
    policy = run.policy
    closed_form = policy.config.model == "pca" and closed_form_pca
    if not closed_form:
        check_batch_size(policy.config, batch_size * (1 + policy.config.relabel_copies), len(run.train_index))
    start = time.perf_counter()
    if closed_form:
        policy.train()  # the relabeled copies of every training state join the SVD's actions
        fit_pca(policy, policy.training_batch(run.fit_batch)[ACTION])
        policy.eval()
        steps = 0
    else:
        fit(policy, run.fit_batch, steps, batch_size, progress)
        policy.calibrate(run.train)
    return training_result(run, steps, time.perf_counter() - start)
