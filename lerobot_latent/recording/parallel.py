"""Recording shards in separate processes and merging them with LeRobot's `aggregate_datasets`."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import select
import shutil
import traceback
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import torch
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.recording.commit import commit, read_commit, refuse_links, remove_recording, repair
from lerobot_latent.recording.episodes import DartNoise, attempt_seeds, record_shard
from lerobot_latent.recording.interrupt import StopFlag, stop_on_signals
from lerobot_latent.tasks.base import LatentTaskConfig

#: multiprocessing context of the workers. A plain fork would copy the parent's torch thread pools and
#: any MuJoCo GL context; a fork server is a fresh process that imports the recording stack once
#: (`WORKER_MODULES`) and forks every worker from that clean state, so workers skip the imports.
CONTEXT = mp.get_context("forkserver")
WORKER_MODULES = ["lerobot_latent.recording.episodes", "robosuite_tasks"]
CONTEXT.set_forkserver_preload(WORKER_MODULES)
#: Thread pools a worker would otherwise size to every core, oversubscribing them K times over.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def single_threaded_children():
    """Processes started within the block run their numeric libraries on one thread each (unless the
    user set these variables); the parent's environment is restored afterwards."""
    previous = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        yield
    finally:
        for name, value in previous.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def split(total: int, parts: int) -> list[int]:
    """`total` split into `parts` near-equal integers, the larger ones first."""
    return [total // parts + (i < total % parts) for i in range(parts)]


def shards_dir(root: Path) -> Path:
    """Where the workers record their shards, next to (not inside) the final dataset."""
    return root.parent / f".{root.name}.shards"


def shard_root(root: Path, worker: int) -> Path:
    """Where worker `worker` records its shard."""
    return shards_dir(root) / f"shard_{worker}"


def merging_dir(root: Path) -> Path:
    """Where the shards are merged before the result is renamed to `root`."""
    return root.parent / f".{root.name}.merging"


def recorder_of(seed: int, num_workers: int, worker: int) -> dict[str, int]:
    """The settings a shard's seeds depend on, as kept in its commit record."""
    return {"seed": seed, "num_workers": num_workers, "worker": worker}


class ParentWatch:
    """A worker's stop flag: set by the parent (or a signal), and also set once the parent has exited, so
    that the workers of a killed recording stop after their current step instead of running on.

    The parent is watched through a pidfd (Linux ≥ 5.3), which cannot be confused with a later process of
    the same pid; elsewhere `os.kill(pid, 0)` checks that the pid still exists.
    """

    def __init__(self, stop: StopFlag, parent_pid: int):
        self.stop = stop
        self.parent_pid = parent_pid
        self.pidfd: int | None = None
        self.parent_gone = False
        if hasattr(os, "pidfd_open"):
            try:
                self.pidfd = os.pidfd_open(parent_pid)
            except ProcessLookupError:
                self.parent_gone = True

    def parent_alive(self) -> bool:
        if not self.parent_gone:
            if self.pidfd is not None:
                self.parent_gone = bool(select.select([self.pidfd], [], [], 0)[0])
            else:
                try:
                    os.kill(self.parent_pid, 0)
                except ProcessLookupError:
                    self.parent_gone = True
        return not self.parent_gone

    def is_set(self) -> bool:
        return self.stop.is_set() or not self.parent_alive()

    def set(self) -> None:
        self.stop.set()


def _worker(
    env_cfg: LatentTaskConfig,
    repo_id: str,
    root: Path,
    num_episodes: int,
    max_attempts: int,
    base_seed: int,
    worker: int,
    num_workers: int,
    video: bool,
    stop: StopFlag,
    events: mp.Queue,
    parent_pid: int,
    dart: DartNoise | None = None,
) -> None:
    """One shard's recording; reports every attempt, then `("done", worker, saved, attempts)` or an error.
    Stops, with its saved episodes committed, once the parent has exited."""
    watch = ParentWatch(stop, parent_pid)
    try:
        torch.set_num_threads(1)
        with stop_on_signals(watch):
            saved, attempts = record_shard(
                env_cfg,
                f"{repo_id}_shard{worker}",
                root,
                num_episodes,
                max_attempts,
                attempt_seeds(base_seed, worker, num_workers),
                video,
                watch,
                on_attempt=lambda success: events.put(("attempt", worker, success)),
                recorder=recorder_of(base_seed, num_workers, worker),
                dart=dart,
            )
        events.put(("done", worker, saved, attempts))
    except BaseException:  # reported to the parent, which re-raises it with the shard's traceback
        events.put(("error", worker, traceback.format_exc()))
    finally:
        if not watch.parent_alive():  # nobody reads the queue: exit without flushing it
            events.cancel_join_thread()


def resume_shards(root: Path, base_seed: int, num_workers: int, num_episodes: int) -> int:
    """Prepare `--resume=true` of a parallel recording; returns the episodes already recorded.

    Shards are repaired back to their last commit (`commit.repair`); a half-merged copy is deleted (the
    shards still hold its episodes). A `root` that exists is a finished merge (it is renamed into place
    only when complete), so shards left next to it are copies and are deleted.
    """
    for folder in (merging_dir(root), shards_dir(root)):
        if folder.exists() or folder.is_symlink():
            refuse_links(folder)
    if merging_dir(root).exists():
        print(f"Deleting the incomplete merge {merging_dir(root)} (its episodes are in the shards).")
        shutil.rmtree(merging_dir(root))
    if root.exists():
        state = repair(root)
        if shards_dir(root).exists():
            print(f"Deleting {shards_dir(root)}: its episodes were merged into {root}.")
            shutil.rmtree(shards_dir(root))
        if state.episodes < num_episodes:
            raise ValueError(
                f"--resume=true: {root} is a finished recording of {state.episodes} episodes and cannot be "
                f"extended to {num_episodes}; record the others into a new --dataset.root."
            )
        return state.episodes
    previous = 0
    for worker in range(num_workers):
        shard = shard_root(root, worker)
        if not shard.exists():
            continue
        state = repair(shard)
        if state.recorder != recorder_of(base_seed, num_workers, worker):
            raise ValueError(
                f"--resume=true: {shard} was recorded with {state.recorder}; resume with the same --seed "
                "and --num_workers as the first run."
            )
        if state.episodes == 0:
            remove_recording(shard)
        previous += state.episodes
    return previous


def merge_shards(
    root: Path, repo_id: str, shards: list[int], recorder: dict[str, int], attempts: int
) -> None:
    """Merge the shards with LeRobot's `aggregate_datasets` into a folder renamed to `root` once complete,
    then delete the shards."""
    merging = merging_dir(root)
    aggregate_datasets(
        repo_ids=[f"{repo_id}_shard{w}" for w in shards],
        aggr_repo_id=repo_id,
        roots=[shard_root(root, w) for w in shards],
        aggr_root=merging,
    )
    commit(LeRobotDataset(repo_id, root=merging, video_backend="pyav"), attempts, recorder)
    os.rename(merging, root)
    shutil.rmtree(shards_dir(root))


def record_parallel(
    env_cfg: LatentTaskConfig,
    repo_id: str,
    root: Path,
    num_episodes: int,
    max_attempts: int,
    base_seed: int,
    num_workers: int,
    video: bool,
    stop: StopFlag,
    on_attempt: Callable[[bool], None],
    resume: bool = False,
    dart: DartNoise | None = None,
) -> tuple[int, int]:
    """Record `num_episodes` episodes in `num_workers` processes, then merge the shards into `root`.

    Worker `w` records `split(num_episodes, K)[w]` episodes from the seeds `base_seed + w + j·K`, so the
    merged dataset is the same on every run. Shards resumed with `resume` (see `resume_shards`) continue
    where they stopped. `stop` (a `CONTEXT.Event`) ends every worker after its current step; the workers
    also stop when this process dies. The shards are merged only once all are complete: after an
    interruption or an error they stay, committed, for `--resume=true`; no run deletes them before their
    episodes are in `root`. `dart` injects DART noise in every worker (`DartNoise`). Returns `(episodes
    saved, attempts)`.
    """
    if resume and root.exists():  # finished already (`resume_shards` checked it holds enough episodes)
        state = read_commit(root)
        return state["episodes"], state["attempts"]
    events = CONTEXT.Queue()
    processes = [
        CONTEXT.Process(
            target=_worker,
            args=(
                env_cfg,
                repo_id,
                shard_root(root, w),
                episodes,
                attempts,
                base_seed,
                w,
                num_workers,
                video,
                stop,
                events,
                os.getpid(),
                dart,
            ),
            name=f"record-shard-{w}",
        )
        for w, (episodes, attempts) in enumerate(
            zip(split(num_episodes, num_workers), split(max_attempts, num_workers), strict=True)
        )
    ]
    with single_threaded_children():
        for process in processes:
            process.start()
    results: dict[int, tuple[int, int]] = {}
    errors: list[str] = []
    while len(results) + len(errors) < num_workers:
        try:
            event = events.get(timeout=0.5)
        except queue.Empty:
            if not any(process.is_alive() for process in processes):
                errors.append("a recording worker exited without reporting (killed?)")
            continue
        if event[0] == "attempt":
            on_attempt(event[2])
        elif event[0] == "done":
            results[event[1]] = event[2], event[3]
        else:
            errors.append(f"shard {event[1]}:\n{event[2]}")
            stop.set()
    for process in processes:
        process.join()
    saved = sum(episodes for episodes, _ in results.values())
    attempts = sum(attempts for _, attempts in results.values())
    if errors:
        raise RuntimeError(
            "Parallel recording failed; the episodes saved so far stay in "
            f"{shards_dir(root)} (continue with --resume=true). Errors in " + "\n".join(errors)
        )
    if stop.is_set():
        print(
            f"Interrupted: the {saved} episodes saved so far are in {shards_dir(root)}; rerun the same "
            "command with --resume=true to finish the recording and merge them into the dataset."
        )
        return saved, attempts
    recorded = [w for w in sorted(results) if results[w][0] > 0]
    if recorded:
        merge_shards(root, repo_id, recorded, recorder_of(base_seed, num_workers, 0), attempts)
    return saved, attempts
