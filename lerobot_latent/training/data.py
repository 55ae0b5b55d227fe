"""Checking a LeRobotDataset, loading it into memory once, and splitting it into train and test episodes."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch
from lerobot.datasets.compute_stats import get_feature_stats
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch import Tensor

from lerobot_latent.foundations.cli import InputMissingError, UsageError

#: Fewer held-out frames than this make the test MSE too noisy to compare models (a warning says so).
MIN_TEST_FRAMES = 100
#: The columns of `meta/episodes` that place each episode in the data files.
EPISODE_BOUNDS = ["episode_index", "length", "dataset_from_index", "dataset_to_index"]
DATA_FILE = ["data/chunk_index", "data/file_index"]


class MetadataMismatchError(UsageError, ValueError):
    """A dataset whose metadata (`meta/info.json`, `meta/episodes/`) does not describe its data files."""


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
    n_frames = int(is_test.sum())
    if n_frames < MIN_TEST_FRAMES:
        logging.getLogger(__name__).warning(
            f"The test split holds out {n_frames} frames ({n_test} episodes, mean length "
            f"{n_frames / n_test:.3g}), fewer than {MIN_TEST_FRAMES}: its MSE says little about unseen "
            "demonstrations. Record more or longer episodes (--dataset.num_episodes), or raise "
            "--test_fraction."
        )
    return torch.as_tensor(np.flatnonzero(~is_test)), torch.as_tensor(np.flatnonzero(is_test))


def record_hint(repo_id: str, root) -> str:
    return (
        f"Record a dataset first, e.g. `lerobot-latent-record --env.type=planar_sine "
        f"--dataset.repo_id={repo_id} --dataset.root={root}`."
    )


def check_dataset_root(repo_id: str, root: str | Path) -> None:
    """Raise an error naming the problem and the fix unless `root` looks like a readable LeRobot dataset.

    Checks, before LeRobot opens anything (which would fall back to the Hub or fail deep inside
    `datasets`): the folder exists and is a folder, has `meta/info.json` and at least one episode,
    every parquet file has its footer, the data's vector widths match the declared shapes, and the data's
    rows are the episodes `meta/episodes` lists, each of its length and bounds (`check_episode_bounds`).
    """
    root = Path(root)
    if not root.exists():
        raise InputMissingError(f"--dataset.root '{root}' does not exist. {record_hint(repo_id, root)}")
    if not root.is_dir():
        raise NotADirectoryError(
            f"--dataset.root '{root}' is a file, not a dataset folder: point it at the folder holding "
            f"meta/ and data/. {record_hint(repo_id, root)}"
        )
    info_file = root / "meta" / "info.json"
    if not info_file.is_file():
        state = "is empty, not a LeRobot dataset" if not any(root.iterdir()) else "has no meta/info.json"
        raise InputMissingError(f"--dataset.root '{root}' {state}. {record_hint(repo_id, root)}")
    try:
        info = json.loads(info_file.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"'{info_file}' is not readable JSON ({error}). Re-record the dataset.") from error
    if not info.get("total_episodes"):
        raise ValueError(
            f"--dataset.root '{root}' holds no episodes (meta/info.json: total_episodes is "
            f"{info.get('total_episodes')}), maybe a recording stopped before its first episode. "
            f"{record_hint(repo_id, root)}"
        )
    for file in sorted(root.glob("*/**/*.parquet")):
        check_parquet_file(file, info_file, info.get("features", {}))
    check_episode_bounds(root, info)


def _mismatch(root: Path, what: str) -> MetadataMismatchError:
    return MetadataMismatchError(
        f"--dataset.root '{root}': {what}, so the metadata does not describe the data (a file replaced or "
        "edited?). Restore the dataset's own files or re-record it."
    )


def check_episode_bounds(root: Path, info: dict) -> None:
    """The data files hold exactly the episodes of `meta/episodes`, each with its `length` rows at its
    `dataset_from_index`..`dataset_to_index` in the file it names, and `info.json`'s totals."""
    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        raise _mismatch(root, "meta/episodes/ holds no episode file")
    try:
        meta = pa.concat_tables([pq.read_table(f, columns=EPISODE_BOUNDS + DATA_FILE) for f in files])
    except (pa.ArrowInvalid, KeyError) as error:
        raise _mismatch(root, f"meta/episodes/ lacks the episode bounds ({error})") from error
    meta = meta.to_pandas().sort_values("episode_index")
    rows = {}  # episode -> (count, first index, last index, data file)
    for file in sorted((root / "data").glob("*/*.parquet")):
        table = pq.read_table(file, columns=["episode_index", "index"])
        episode, index = table["episode_index"].to_numpy(), table["index"].to_numpy()
        for e in np.unique(episode):
            mine = index[episode == e]
            rows[int(e)] = (len(mine), int(mine.min()), int(mine.max()), file.relative_to(root).as_posix())
    data_path = info.get("data_path", "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet")
    for entry in meta.itertuples(index=False):
        e, length, start, stop = (int(v) for v in entry[:4])
        where = data_path.format(chunk_index=int(entry[4]), file_index=int(entry[5]))
        said = f"episode {e}: meta/episodes says length {length}, rows {start}..{stop - 1} in {where}"
        if length < 1 or stop - start != length:
            raise _mismatch(root, f"{said}, which is not an episode")
        count, first, last, file = rows.pop(e, (0, None, None, where))
        if (count, first, last, file) != (length, start, stop - 1, where):
            found = f"{count} rows, {first}..{last} in {file}" if count else "no rows"
            raise _mismatch(root, f"{said}, but the data holds {found}")
    if rows:
        raise _mismatch(root, f"the data holds episodes {sorted(rows)[:10]} that meta/episodes does not list")
    for name, value in (("total_episodes", len(meta)), ("total_frames", int(meta["length"].sum()))):
        if info.get(name) != value:
            raise _mismatch(root, f"meta/info.json says {name} {info.get(name)}, meta/episodes {value}")


def check_parquet_file(file: Path, info_file: Path, features: dict) -> None:
    """The parquet file has its footer, and its fixed-size vectors have the widths `info.json` declares."""
    try:
        schema = pq.ParquetFile(file).schema_arrow
    except (pa.ArrowInvalid, OSError) as error:
        raise ValueError(
            f"'{file}' is not a readable parquet file ({error}); it was probably cut short by an "
            "interrupted recording. Re-record the dataset, or resume the recording if it supports it."
        ) from error
    for key, feature in features.items():
        if key not in schema.names or not pa.types.is_fixed_size_list(schema.field(key).type):
            continue
        declared = tuple(feature.get("shape", ()))
        width = schema.field(key).type.list_size
        if int(np.prod(declared)) != width:
            raise ValueError(
                f"'{info_file}' declares '{key}' with shape {declared}, but '{file}' holds {width} "
                "values per frame. Fix the shape in meta/info.json or re-record the dataset."
            )


def non_finite_frames(dataset: LeRobotDataset, columns: dict[str, Tensor]) -> tuple[np.ndarray, list[str]]:
    """Mask of frames whose columns are all finite, and 'episode E frame F (keys)' for the others."""
    bad_keys = {
        key: ~torch.isfinite(value.reshape(len(value), -1)).all(dim=1).numpy()
        for key, value in columns.items()
    }
    bad = np.logical_or.reduce(list(bad_keys.values()))
    if not bad.any():
        return ~bad, []
    ids = dataset.hf_dataset.select_columns(["episode_index", "frame_index"]).with_format("numpy")[:]
    places = []
    for i in np.flatnonzero(bad):
        keys = ", ".join(key for key, mask in bad_keys.items() if mask[i])
        places.append(f"episode {int(ids['episode_index'][i])} frame {int(ids['frame_index'][i])} ({keys})")
    return ~bad, places


def recomputed_stats(stats: dict, columns: dict[str, Tensor]) -> dict:
    """`stats` with the entries of `columns` recomputed from those (finite) columns, as LeRobot does."""
    stats = dict(stats)
    for key, value in columns.items():
        stats[key] = get_feature_stats(value.numpy().astype(np.float64), axis=0, keepdims=False)
    return stats


def stats_are_finite(stats: dict, keys: list[str]) -> bool:
    """Whether every statistic of `keys` is finite."""
    return all(
        np.all(np.isfinite(np.asarray(value, dtype=np.float64)))
        for key in keys
        for value in (stats or {}).get(key, {}).values()
    )


def check_stats(stats: dict, keys: list[str], root) -> None:
    """Refuse statistics of `keys` that are not finite (they would poison the normalization)."""
    for key in keys:
        for name, value in (stats or {}).get(key, {}).items():
            if not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
                raise ValueError(
                    f"'{Path(root) / 'meta' / 'stats.json'}': {key}.{name} is not finite. Recompute the "
                    "statistics, or pass --drop_non_finite=true to recompute them from the finite frames."
                )


def finite_columns(
    dataset: LeRobotDataset, keys: list[str], drop_non_finite: bool
) -> tuple[dict[str, Tensor], np.ndarray, dict]:
    """The columns `keys`, the episode of each frame and the statistics, with no non-finite value.

    Frames holding a NaN or inf are refused with an error naming them, or dropped (and the statistics
    of `keys` recomputed without them) when `drop_non_finite`.
    """
    raw = load_columns(dataset, keys)
    episodes = episode_indices(dataset)
    keep, places = non_finite_frames(dataset, raw)
    stats = dataset.meta.stats
    if places:
        shown = "; ".join(places[:10]) + ("; ..." if len(places) > 10 else "")
        if not drop_non_finite:
            raise ValueError(
                f"Dataset '{dataset.repo_id}' has non-finite values (NaN or inf) in {len(places)} frame(s): "
                f"{shown}. Fix or re-record those episodes, or pass --drop_non_finite=true to train without "
                "these frames."
            )
        print(f"Dropped {len(places)} of {len(keep)} frames with non-finite values: {shown}")
        raw = {key: value[torch.from_numpy(keep)] for key, value in raw.items()}
        episodes = episodes[keep]
    if places or (drop_non_finite and not stats_are_finite(stats, keys)):
        stats = recomputed_stats(stats, raw)
    check_stats(stats, keys, dataset.root)
    return raw, episodes, stats
