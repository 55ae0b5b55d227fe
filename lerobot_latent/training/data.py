"""Loading a LeRobotDataset into memory once, and splitting it into train and test episodes."""

from __future__ import annotations

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch import Tensor


def load_columns(dataset: LeRobotDataset, keys: list[str]) -> dict[str, Tensor]:
    """The given feature columns of the whole dataset as float32 tensors, in one read."""
    missing = [key for key in keys if key not in dataset.features]
    if missing:
        raise ValueError(
            f"Dataset '{dataset.repo_id}' has no feature {missing}; it has {sorted(dataset.features)}. "
            "The latent_action policy trains on 'observation.state' and 'action' pairs: record them "
            "(e.g. with lerobot-latent-record) or set --policy.condition_keys."
        )
    table = dataset.hf_dataset.select_columns(keys).with_format("numpy")[:]
    return {key: torch.as_tensor(np.asarray(table[key], dtype=np.float32)) for key in keys}


def episode_indices(dataset: LeRobotDataset) -> np.ndarray:
    """Episode index of every frame."""
    return np.asarray(
        dataset.hf_dataset.select_columns(["episode_index"]).with_format("numpy")[:]["episode_index"]
    )


def split_by_episode(episode_index: np.ndarray, test_fraction: float, seed: int) -> tuple[Tensor, Tensor]:
    """Frame indices of the train and test splits; whole episodes go to one side (held out by episode)."""
    episodes = np.unique(episode_index)
    if len(episodes) < 2:
        raise ValueError(
            f"Holding out a test split needs at least 2 episodes, the dataset has {len(episodes)}. "
            "Record more episodes (--dataset.num_episodes)."
        )
    if not 0 < test_fraction < 1:
        raise ValueError(f"--test_fraction must be in (0, 1), got {test_fraction}.")
    n_test = min(len(episodes) - 1, max(1, round(test_fraction * len(episodes))))
    test_episodes = np.random.default_rng(seed).permutation(episodes)[:n_test]
    is_test = np.isin(episode_index, test_episodes)
    return torch.as_tensor(np.flatnonzero(~is_test)), torch.as_tensor(np.flatnonzero(is_test))
