"""`lerobot-latent-check-checkpoint`: check a checkpoint without loading any code from it.

Example:
    lerobot-latent-check-checkpoint --path=outputs/train/cvae/pretrained_model
    lerobot-latent-check-checkpoint --path=user/sine_cvae      # a Hub repo (downloads files only)
    lerobot-latent-check-checkpoint outputs/train/cvae/pretrained_model   # same as --path=

It reads the files as data (JSON and safetensors) and reports every problem: processor steps outside
the allowlist or naming a class to import, non-finite weights or statistics, shapes that disagree
with the config, action limits that are non-finite, of the wrong length or with min > max, and a
postprocessor without the safety step. Exit status 0 means our loaders accept the checkpoint.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import draccus

from lerobot_latent.checkpoints.validation import checkpoint_problems
from lerobot_latent.foundations.checkpoint_files import resolve_checkpoint_dir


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
    problems = checkpoint_problems(folder)
    if problems:
        print(f"REFUSED: {folder} ({len(problems)} problem(s))")
        for problem in problems:
            print(f"  - {problem}")
        return 1
    print(
        f"OK: {folder} is a latent_action checkpoint with allowed processor steps, finite weights, "
        "statistics and limits, and shapes that match its config."
    )
    return 0


def main() -> None:
    args = sys.argv[1:]
    if len(args) == 1 and not args[0].startswith("-"):
        args = [f"--path={args[0]}"]  # `lerobot-latent-check-checkpoint PATH_OR_REPO` works too
    sys.exit(check(draccus.parse(CheckCheckpointConfig, args=args)))


if __name__ == "__main__":
    main()
