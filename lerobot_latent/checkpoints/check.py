"""`lerobot-latent-check-checkpoint`: check a checkpoint without loading any code from it.

Example:
    lerobot-latent-check-checkpoint --path=outputs/train/cvae/pretrained_model
    lerobot-latent-check-checkpoint --path=user/sine_cvae      # a Hub repo (downloads files only)
    lerobot-latent-check-checkpoint outputs/train/cvae/pretrained_model   # same as --path=

It reads the files as data (JSON and safetensors) and reports every problem: files that are not
regular files in the folder (a FIFO, a device, a link out of it), processor steps outside the allowlist
or naming a class to import, non-finite weights or statistics, tensors whose dtype or shape disagrees
with the config, a non-positive `latent_scale` or normalizing spread, an `eps` that is not small and
positive, a device this machine lacks, action limits that are non-finite, of the wrong length or with
min > max, and a postprocessor without the safety step after the unnormalizer. Only then does it load
the checkpoint as our loaders do (allowed steps only) and reports whatever still fails, so that exit
status 0 means exactly that our loaders accept the checkpoint.
"""

from __future__ import annotations

import contextlib
import io
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus

from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.checkpoints.validation import checkpoint_problems
from lerobot_latent.foundations.checkpoint_files import CheckpointError, resolve_checkpoint_dir


@dataclass
class CheckCheckpointConfig:
    """`lerobot-latent-check-checkpoint` configuration.

    Args:
        path: A `pretrained_model` folder or a Hub model repo id.
    """

    path: str = ""


def check(cfg: CheckCheckpointConfig) -> int:
    """Print the verdict on `cfg.path`; return the exit status (0: accepted, 1: refused)."""
    if not cfg.path:
        print("Give the checkpoint to check: --path=PATH_OR_REPO", file=sys.stderr)
        return 2
    try:
        folder = resolve_checkpoint_dir(cfg.path)
    except (FileNotFoundError, NotADirectoryError) as error:
        print(f"REFUSED: {error}")
        return 1
    problems = verdict(folder)
    if problems:
        print(f"REFUSED: {folder} ({len(problems)} problem(s))")
        for problem in problems:
            print(f"  - {problem}")
        return 1
    print(
        f"OK: {folder} is a latent_action checkpoint with regular files, allowed processor steps, finite "
        "weights, statistics and limits, tensors whose dtypes and shapes match its config, and it loads."
    )
    return 0


def verdict(folder: Path) -> list[str]:
    """The problems of `folder`: the data checks, then (if none) whatever our loaders still fail on."""
    try:
        problems = checkpoint_problems(folder)
        if not problems:
            with contextlib.redirect_stdout(io.StringIO()):  # LeRobot prints where it loads weights from
                load_checkpoint(folder)
    except CheckpointError as error:
        return error.problems
    except Exception as error:  # the checker reports; it never crashes on a checkpoint
        return [f"{folder}: the loaders fail on it: {type(error).__name__}: {' '.join(str(error).split())}"]
    return problems


def main() -> None:
    args = sys.argv[1:]
    if len(args) == 1 and not args[0].startswith("-"):
        args = [f"--path={args[0]}"]  # `lerobot-latent-check-checkpoint PATH_OR_REPO` works too
    sys.exit(check(draccus.parse(CheckCheckpointConfig, args=args)))


if __name__ == "__main__":
    main()
