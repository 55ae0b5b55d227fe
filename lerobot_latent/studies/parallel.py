"""A study's conditions side by side, one process each, on the machine's cores.

A condition (`rollouts.run_condition`) is self-contained: its participants are seeded by the study's seed
and its trials by their index, so a condition gives the same trials in whichever process it runs, and a
study's results do not depend on the number of processes. The workers come from the recorder's fork server
(`recording.parallel.CONTEXT`: fresh processes, not copies of this one's torch thread pools), run one torch
thread each, as the study does, and ignore Ctrl-C: an interrupted study stops them (`Pool.terminate`)
and keeps the conditions that had finished.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

from lerobot_latent.policies import (  # noqa: F401  (registers every interface type, in the workers too)
    end_effector,
    latent_action,
    shared_autonomy,
)
from lerobot_latent.recording.parallel import CONTEXT, single_threaded_children
from lerobot_latent.studies.rollouts import Trial, run_condition
from lerobot_latent.tasks.base import LatentTaskConfig

#: One condition: its name, the env config and checkpoint, and `run_condition`'s other arguments.
Job = tuple[str, LatentTaskConfig, Path, dict[str, Any]]


def _start_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the workers
    torch.set_num_threads(1)


def _run(job: Job) -> tuple[str, list[Trial]]:
    name, env_cfg, path, kwargs = job
    return name, run_condition(env_cfg, path, **kwargs)


def run_conditions(jobs: list[Job], workers: int) -> Iterator[tuple[str, list[Trial]]]:
    """Each job's trials, `(name, trials)` as the conditions finish: in this process, in order, with
    `workers <= 1` or a single job, else in `min(workers, len(jobs))` worker processes."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield _run(job)
        return
    with single_threaded_children():
        pool = CONTEXT.Pool(min(workers, len(jobs)), initializer=_start_worker)
    try:
        yield from pool.imap_unordered(_run, jobs)
        pool.close()
    finally:
        pool.terminate()
        pool.join()
