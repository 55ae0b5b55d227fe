"""What every `lerobot-latent-*` command shares: a flag its config refuses ends with that message, and
an output folder is never overwritten unless asked.

draccus wraps a config's own `__post_init__` error in "Couldn't instantiate class ... using the given
arguments" and prints a long traceback; `run_cli` shows the config's message instead (the flag and its
fix) and exits with status 2, as argparse does for a bad argument; so do draccus' own complaints (a
missing or unknown field) and the `UsageError`s a command raises while it runs (an output folder that
exists, an input that is missing). Other errors keep their traceback.
"""

from __future__ import annotations

import errno
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from draccus.utils import DecodingError, ParsingError

T = TypeVar("T")


class UsageError(Exception):
    """An error in what the user asked for, whose message names the flag and the fix: `run_cli` prints
    it on one line instead of a traceback."""


class OutputExistsError(UsageError, FileExistsError):
    """An output folder or file that a command would overwrite."""


class InputMissingError(UsageError, FileNotFoundError):
    """An input (dataset, checkpoint, run folder) that is not where a flag says."""


class DiskFullError(UsageError, OSError):
    """The disk filled up while a command wrote its output (the message says what was kept)."""


def is_disk_full(error: BaseException | None) -> bool:
    """Whether `error`, or an error that caused it, is "no space left on device": an `OSError` ENOSPC, or
    a message carrying it (safetensors' `SafetensorError`, a worker's traceback)."""
    while error is not None:
        if isinstance(error, OSError) and error.errno == errno.ENOSPC:
            return True
        if "No space left on device" in str(error) or "StorageFull" in str(error):
            return True
        error = error.__cause__ or error.__context__
    return False


def config_error(error: ParsingError) -> Exception | None:
    """What to tell the user: the `ValueError` a config raised while draccus built it, or draccus' own
    complaint (a missing or unknown field, a value of the wrong type: its message names the field);
    `None` for any other failure (a bug keeps its traceback)."""
    while isinstance(error.__cause__, ParsingError):
        error = error.__cause__
    if error.__cause__ is None or isinstance(error, DecodingError):
        return error
    return error.__cause__ if isinstance(error.__cause__, (ValueError, UsageError)) else None


def run_cli(cli: Callable[[], T]) -> T:
    """Run a draccus-wrapped command; a refused config prints `<command>: error: <message>`, exit 2."""
    try:
        return cli()
    except (ParsingError, UsageError) as error:
        refused = error if isinstance(error, UsageError) else config_error(error)
        if refused is None:
            raise
        print(f"{Path(sys.argv[0]).name}: error: {refused}", file=sys.stderr)
        raise SystemExit(2) from None


def fresh_output_dir(output_dir: str | Path, overwrite: bool, alternative: str = "") -> Path:
    """`output_dir`, created; a non-empty one is refused unless `overwrite` (then emptied first).
    `alternative` adds another way out to the message (e.g. a resume flag)."""
    output_dir = Path(output_dir)
    if output_dir.exists() and any(output_dir.iterdir()):
        if not overwrite:
            raise OutputExistsError(
                f"--output_dir '{output_dir}' is not empty. Choose a new folder or pass --overwrite=true"
                f"{alternative}."
            )
        shutil.rmtree(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    return output_dir
