"""Graceful stop on Ctrl-C (SIGINT) or SIGTERM: the recorder finishes cleanly instead of dying mid-write."""

from __future__ import annotations

import signal
from contextlib import contextmanager
from types import FrameType
from typing import Protocol


class StopFlag(Protocol):
    """What the recording loops poll: a `threading.Event` or a `multiprocessing.Event`."""

    def is_set(self) -> bool: ...

    def set(self) -> None: ...


@contextmanager
def stop_on_signals(stop: StopFlag):
    """Within the block, SIGINT and SIGTERM set `stop` (the loops then end after the current step); a second
    signal raises `KeyboardInterrupt` to force the exit. The previous handlers are restored afterwards."""

    def handler(signum: int, frame: FrameType | None) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
