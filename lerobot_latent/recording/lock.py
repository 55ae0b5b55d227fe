"""One recorder per dataset root: an exclusive `flock` on a lock file next to the root.

The lock file cannot live inside the root, which LeRobot creates itself (and refuses if it exists); it
is `.<root name>.lock` beside it, like the parallel recorder's shards. It holds the holder's pid, so that a
second recorder can say who records. The kernel drops the lock when its holder dies, even by SIGKILL; the
file is removed when the holder finishes.
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from lerobot_latent.foundations.cli import UsageError


class RootLockedError(UsageError):
    """Another recorder holds the lock of the dataset root."""


def lock_path(root: Path) -> Path:
    """The lock file of `root`, next to it."""
    return root.parent / f".{root.name}.lock"


def _holder(fd: int) -> str:
    """The pid written by the lock's holder (which writes it right after taking the lock)."""
    for _ in range(20):
        pid = os.pread(fd, 32, 0).decode(errors="replace").strip()
        if pid:
            return pid
        time.sleep(0.05)
    return "unknown"


@contextmanager
def root_lock(root: Path) -> Iterator[None]:
    """Hold the lock of `root` within the block; raise `RootLockedError` (naming the holder's pid) at once
    if another recorder holds it."""
    path = lock_path(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RootLockedError(
                f"--dataset.root={root} is being recorded by another lerobot-latent-record (pid {holder}, "
                f"lock {path}). Wait for it to finish or stop it, or record into another --dataset.root."
            ) from None
        try:  # the holder removes the file when it finishes: make sure ours is still the one at `path`
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    try:
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)
