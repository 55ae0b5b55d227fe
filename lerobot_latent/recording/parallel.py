"""Recording shards in separate processes and merging them with LeRobot's `aggregate_datasets`."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import shutil
import traceback
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import torch
from lerobot.datasets.aggregate import aggregate_datasets

from lerobot_latent.recording.episodes import attempt_seeds, record_shard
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


def shard_root(root: Path, worker: int) -> Path:
    """Where worker `worker` writes its shard, next to (not inside) the final dataset."""
    return root.parent / f".{root.name}.shards" / f"shard_{worker}"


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
) -> None:
    """One shard's recording; reports every attempt, then `("done", worker, saved, attempts)` or an error."""
    try:
        torch.set_num_threads(1)
        with stop_on_signals(stop):
            saved, attempts = record_shard(
                env_cfg,
                f"{repo_id}_shard{worker}",
                root,
                num_episodes,
                max_attempts,
                attempt_seeds(base_seed, worker, num_workers),
                video,
                stop,
                on_attempt=lambda success: events.put(("attempt", worker, success)),
            )
        events.put(("done", worker, saved, attempts))
    except BaseException:  # reported to the parent, which re-raises it with the shard's traceback
        events.put(("error", worker, traceback.format_exc()))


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
) -> tuple[int, int]:
    """Record `num_episodes` episodes in `num_workers` processes, then merge the shards into `root`.

    Worker `w` records `split(num_episodes, K)[w]` episodes from the seeds `base_seed + w + j·K`, so the
    merged dataset is the same on every run. `stop` (a `CONTEXT.Event`) ends every worker after its
    current step; the shards recorded so far are still merged. Returns `(episodes saved, attempts)`.
    """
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
    try:
        recorded = [w for w in sorted(results) if results[w][0] > 0]
        if recorded:
            aggregate_datasets(
                repo_ids=[f"{repo_id}_shard{w}" for w in recorded],
                aggr_repo_id=repo_id,
                roots=[shard_root(root, w) for w in recorded],
                aggr_root=root,
            )
    finally:
        shutil.rmtree(shard_root(root, 0).parent, ignore_errors=True)
    if errors:
        raise RuntimeError("Parallel recording failed in " + "\n".join(errors))
    return sum(saved for saved, _ in results.values()), sum(attempts for _, attempts in results.values())
