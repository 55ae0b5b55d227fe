"""Recordings that survive a hard kill: every saved episode is committed to disk, and a root left by a kill
is repaired back to its last commit.

LeRobot 0.4.4's `LeRobotDataset` keeps its parquet writers (frames in `data/`, episode metadata in
`meta/episodes/`) open until `finalize()`, and a parquet file without its footer cannot be read: a kill
then loses every episode of the file. After each saved episode, `commit` closes both writers and makes the
next episode start new files, through the path LeRobot itself takes when it resumes a dataset (each
episode then has its own data, metadata and video files). It then writes the *commit record*
`meta/recording_commit.json` (atomically: a temporary file renamed over the old one) with what makes the
root consistent at that point: `info.json`, `stats.json` and the task list, the files the committed
episodes own, and the recorder's attempt count, so that a resumed recording draws the same seeds as an
uninterrupted one.

A kill can only hit the episode in progress. While it is simulated, nothing is open, and the root loads
as it is; during its save (a small part of the time), the root may hold an unreadable parquet file or a
`info.json` that counts it. `repair` restores the small metadata files from the commit record and deletes
the data, metadata and video files (and LeRobot's temporary frames and videos) that no committed episode
owns. It deletes only files named as LeRobot names the ones it writes, leaves every other file alone, and
refuses a root that holds a symbolic link (a repair through it would touch files outside the root).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import DEFAULT_TASKS_PATH, INFO_PATH, STATS_PATH, load_stats, write_tasks

from lerobot_latent.foundations.cli import OutputExistsError, UsageError

#: The commit record, next to LeRobot's own metadata (LeRobot ignores it).
COMMIT_PATH = Path("meta/recording_commit.json")
#: Folders whose files belong to episodes (the commit record lists the committed ones).
EPISODE_DIRS = ("data", "meta/episodes", "videos")
#: The files LeRobot writes for an episode (`DEFAULT_DATA_PATH`, `DEFAULT_EPISODES_PATH`,
#: `DEFAULT_VIDEO_PATH`, `DEFAULT_IMAGE_PATH`), relative to the root: the only ones a repair deletes.
RECORDER_FILE = re.compile(
    r"(data|meta/episodes)/chunk-\d+/file-\d+\.parquet|videos/[^/]+/chunk-\d+/file-\d+\.mp4"
    r"|images/[^/]+/episode-\d+/frame-\d+\.png"
)
#: LeRobot's temporary video folders (`tempfile.mkdtemp(dir=root)`).
TEMP_DIR = re.compile(r"tmp[a-z0-9_]{8}")
#: The root's metadata files that a recording writes besides the episodes' (and the dataset card).
METADATA_FILES = (INFO_PATH, STATS_PATH, DEFAULT_TASKS_PATH, str(COMMIT_PATH), "README.md")


@dataclass(frozen=True)
class Commit:
    """What the commit record says about a root.

    Attributes:
        episodes: Committed episodes.
        frames: Their frames.
        attempts: Demonstrations attempted until the last commit (failed ones included).
        recorder: The recorder's settings that the seeds depend on (`seed`, `num_workers`, `worker`).
    """

    episodes: int
    frames: int
    attempts: int
    recorder: dict[str, int]


def episode_files(root: Path) -> list[str]:
    """Files under the episode folders, relative to `root`, sorted."""
    return sorted(
        str(path.relative_to(root))
        for folder in EPISODE_DIRS
        if (root / folder).is_dir()
        for path in (root / folder).rglob("*")
        if path.is_file()
    )


class LinkedRootError(UsageError, ValueError):
    """A dataset root that holds a symbolic link, which a recording refuses to write or delete through."""


def refuse_links(root: Path) -> None:
    """Raise a `LinkedRootError` naming the first symbolic link in `root` (or `root` itself, if it is one)."""
    links = [root] if root.is_symlink() else []
    for folder, dirs, files in os.walk(root) if not links else ():
        links += [Path(folder) / name for name in sorted(dirs + files) if (Path(folder) / name).is_symlink()]
        if links:
            break
    if links:
        raise LinkedRootError(
            f"--dataset.root={root} holds a symbolic link, {links[0]}: a recording never writes or deletes "
            "through links (they may point outside the root). Replace it by the folder or file it points "
            "to, or record into a new --dataset.root."
        )


def _remove_emptied(path: Path, stop: Path) -> None:
    """Remove the empty folders from `path` up to (not including) `stop`."""
    while path != stop and path.is_dir() and not any(path.iterdir()):
        path.rmdir()
        path = path.parent


def temporary_frames(root: Path) -> list[str]:
    """LeRobot's temporary image files (`images/`), relative to `root`."""
    images = root / "images"
    if not images.is_dir():
        return []
    return sorted(str(path.relative_to(root)) for path in images.rglob("*") if path.is_file())


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _start_new_files(dataset: LeRobotDataset) -> None:
    """Close the open parquet writers and make the next episode start new data, metadata and video files.

    With `latest_episode` unset, LeRobot's save path takes its *resume* branch, which reads the last
    episode's file indices from `meta.episodes[-1]` and moves to the next file. Only that entry is read
    while recording, so it is given as a one-element list instead of reloading every metadata file.
    """
    dataset._close_writer()
    dataset.meta._close_writer()
    last_meta = dataset.meta.latest_episode
    if last_meta is None:  # nothing saved yet: the first episode starts the first files anyway
        return
    last = {key: value[0] if isinstance(value, list) else value for key, value in last_meta.items()}
    last.update(
        {key: value for key, value in dataset.latest_episode.items() if key.startswith(("data/", "dataset_"))}
    )
    dataset.meta.episodes = [last]
    dataset.latest_episode = None
    dataset.meta.latest_episode = None


def commit(dataset: LeRobotDataset, attempts: int, recorder: dict[str, int]) -> None:
    """Make every episode saved so far durable (see the module docstring); call after each save."""
    _start_new_files(dataset)
    root = dataset.root
    stats_path = root / STATS_PATH
    # Go on from the statistics as a resumed recording reads them (`stats.json`, in float64): LeRobot
    # aggregates the next episodes onto the ones in memory, which may be float32, and the dataset's
    # statistics would then depend on whether the recording was interrupted (by about 1e-9).
    if stats_path.exists():
        dataset.meta.stats = load_stats(root)
    tasks = [] if dataset.meta.tasks is None else list(dataset.meta.tasks.sort_values("task_index").index)
    record = {
        "episodes": dataset.meta.total_episodes,
        "frames": dataset.meta.total_frames,
        "attempts": attempts,
        "recorder": recorder,
        "info": dataset.meta.info,
        "stats": json.loads(stats_path.read_text()) if stats_path.exists() else None,
        "tasks": tasks,
        "files": episode_files(root),
    }
    _write_atomic(root / COMMIT_PATH, json.dumps(record, indent=2))


def read_commit(root: Path) -> dict[str, Any] | None:
    """The commit record of `root`, or `None` if it has none."""
    path = root / COMMIT_PATH
    return json.loads(path.read_text()) if path.is_file() else None


def repair(root: Path) -> Commit:
    """Bring `root` back to its last commit: restore `info.json`, `stats.json` and `tasks.parquet` from the
    commit record, and delete the files of the episode that was being saved. Returns the commit.

    Raises `FileNotFoundError` if the root has no commit record (it was not written by this recorder), and
    `LinkedRootError` if it holds a symbolic link.
    """
    refuse_links(root)
    record = read_commit(root)
    if record is None:
        raise FileNotFoundError(
            f"{root} has no {COMMIT_PATH}: it was not recorded by lerobot-latent-record, which cannot "
            "repair it. Record into a new --dataset.root."
        )
    committed = set(record["files"])
    for name in episode_files(root) + temporary_frames(root):
        if name not in committed and RECORDER_FILE.fullmatch(name):
            (root / name).unlink()
            _remove_emptied((root / name).parent, root)
    features = record["info"]["features"]
    videos = [re.escape(key) for key, feature in features.items() if feature["dtype"] == "video"]
    temporary_video = re.compile(rf"({'|'.join(videos)})_(\d+|streaming)\.mp4")
    for path in root.iterdir():  # LeRobot's temporary videos of the episode in progress
        if path.is_dir() and TEMP_DIR.fullmatch(path.name):
            for video in path.iterdir():
                if videos and video.is_file() and temporary_video.fullmatch(video.name):
                    video.unlink()
            _remove_emptied(path, root)
    _write_atomic(root / INFO_PATH, json.dumps(record["info"], indent=4, ensure_ascii=False))
    stats_path = root / STATS_PATH
    if record["stats"] is None:
        stats_path.unlink(missing_ok=True)
    else:
        _write_atomic(stats_path, json.dumps(record["stats"], indent=4, ensure_ascii=False))
    if record["tasks"]:
        write_tasks(pd.DataFrame({"task_index": range(len(record["tasks"]))}, index=record["tasks"]), root)
    else:
        (root / DEFAULT_TASKS_PATH).unlink(missing_ok=True)
    return Commit(record["episodes"], record["frames"], record["attempts"], record["recorder"])


def remove_recording(root: Path) -> None:
    """Delete a repaired root that holds no episode: the files its recording wrote, then the root, which
    must then be empty; anything else in it is refused, naming it, and kept."""
    refuse_links(root)
    record = read_commit(root) or {"files": []}
    for name in [*record["files"], *METADATA_FILES]:
        path = root / name
        if path.is_file():
            path.unlink()
            _remove_emptied(path.parent, root)
    others = sorted(str(path.relative_to(root)) for path in root.rglob("*") if not path.is_dir())
    if others:
        raise OutputExistsError(
            f"--dataset.root={root} holds no recorded episode but files the recorder did not write: "
            f"{others[:5]}. Move them out and rerun, or record into a new --dataset.root."
        )
    for folder in sorted(root.rglob("*"), reverse=True):
        folder.rmdir()
    root.rmdir()
