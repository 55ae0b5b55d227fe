"""The files of a checkpoint folder, read as data: where it is, its JSON, and the processor gate.

Every loader of the project goes through `refuse_unsafe_processors` before LeRobot parses a processor
JSON (LeRobot imports whatever class a step names). `CheckpointError` lists every problem found; the
deeper checks that need the policy classes live in `lerobot_latent.checkpoints.validation`. No file is
opened before `os.lstat` says it is a regular file (or a link to one inside the folder): a FIFO or a
device would block the reader forever.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from huggingface_hub import snapshot_download
from huggingface_hub.constants import CONFIG_NAME, SAFETENSORS_SINGLE_FILE
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_latent.foundations.processor_allowlist import (
    is_plain_safetensors_name,
    processor_problems,
    safety_step_problems,
)

PREPROCESSOR_FILE = f"{POLICY_PREPROCESSOR_DEFAULT_NAME}.json"
POSTPROCESSOR_FILE = f"{POLICY_POSTPROCESSOR_DEFAULT_NAME}.json"


class CheckpointError(ValueError):
    """A checkpoint our loaders refuse; the message lists every problem found."""

    def __init__(self, path: Path, problems: list[str]):
        self.path, self.problems = path, problems
        listed = "\n".join(f"  - {problem}" for problem in problems)
        super().__init__(
            f"Refusing to load the checkpoint '{path}' ({len(problems)} problem(s)):\n{listed}\n"
            "Check a checkpoint with `lerobot-latent-check-checkpoint --path=PATH_OR_REPO`; retrain it "
            "with `lerobot-latent-train` if it is yours, and never load an untrusted one with LeRobot's "
            "own loaders (see the README, 'Loading shared checkpoints')."
        )


def resolve_checkpoint_dir(path_or_repo_id: str | Path) -> Path:
    """A local folder holding the checkpoint: `path_or_repo_id` itself, or a Hub snapshot of it."""
    path = Path(path_or_repo_id)
    if path.is_dir():
        return path
    if path.exists():
        raise NotADirectoryError(
            f"'{path_or_repo_id}' is a file, not a checkpoint folder. Pass the `pretrained_model` folder."
        )
    if str(path_or_repo_id).startswith((".", "/")):
        raise FileNotFoundError(f"'{path_or_repo_id}' is not a checkpoint folder.")
    try:
        return Path(snapshot_download(repo_id=str(path_or_repo_id), repo_type="model"))
    except Exception as error:
        raise FileNotFoundError(
            f"'{path_or_repo_id}' is neither a local checkpoint folder nor a reachable Hub model repo "
            f"({type(error).__name__}). Pass the path of a `pretrained_model` folder."
        ) from error


def refuse_unsafe_processors(path_or_repo_id: str | Path) -> None:
    """Refuse special files, processor JSONs that name a class to import or a step outside the
    allowlist, and a postprocessor without `latent_action_safety` after its unnormalizer.

    The gate `SafeLoadingPolicy.from_pretrained` runs, so that LeRobot's own CLIs (`lerobot-eval`,
    `lerobot-record --policy.path=...`), which load the policy before its processors, stop an unsafe
    checkpoint before `make_pre_post_processors` imports anything. Missing processor files are not
    an error here (a policy may be saved alone); `validate_checkpoint` checks everything else.
    """
    path = Path(path_or_repo_id)
    if not path.is_dir():
        try:
            path = Path(
                snapshot_download(
                    repo_id=str(path_or_repo_id),
                    repo_type="model",
                    allow_patterns=[PREPROCESSOR_FILE, POSTPROCESSOR_FILE],
                )
            )
        except Exception as error:
            raise FileNotFoundError(
                f"Could not fetch the processor files of '{path_or_repo_id}' to check them "
                f"({type(error).__name__}); refusing to load it unchecked."
            ) from error
    problems = checkpoint_file_problems(path)
    if problems:
        raise CheckpointError(path, problems)
    for name in (PREPROCESSOR_FILE, POSTPROCESSOR_FILE):
        if (path / name).is_file():
            data, problem = read_json(path / name)
            found = [problem] if problem else [f"{path / name}: {r}" for r in processor_problems(data)]
            if name == POSTPROCESSOR_FILE and not found:
                found = [f"{path / name}: {r}" for r in safety_step_problems(data["steps"])]
            problems.extend(found)
    if problems:
        raise CheckpointError(path, problems)


#: The kinds of non-regular files `os.lstat` can report, for the messages.
FILE_KINDS = {
    stat.S_IFIFO: "FIFO (named pipe)",
    stat.S_IFCHR: "character device",
    stat.S_IFBLK: "block device",
    stat.S_IFSOCK: "socket",
    stat.S_IFDIR: "directory",
}


def allowed_roots(folder: Path) -> list[Path]:
    """Where the files of `folder` may live: the folder itself, and for a Hub snapshot its cache's blobs."""
    real = folder.resolve()
    roots = [real]
    if real.parent.name == "snapshots":  # huggingface_hub links snapshots/<rev>/<file> to ../../blobs/<sha>
        roots.append(real.parent.parent / "blobs")
    return roots


def file_problem(folder: Path, name: str) -> str | None:
    """Why the checkpoint file `folder / name` may not be opened (None: a regular file, or absent).

    Only `os.lstat`/`os.stat` look at it (neither opens it): a link must point inside the folder.
    """
    file = folder / name
    try:
        mode = os.lstat(file).st_mode
    except FileNotFoundError:
        return None
    except OSError as error:
        return f"{file}: cannot be inspected ({error.strerror})"
    if stat.S_ISLNK(mode):
        target = Path(os.path.realpath(file))
        if not any(target.is_relative_to(root) for root in allowed_roots(folder)):
            return (
                f"{file}: a symbolic link to '{target}', outside the checkpoint folder; replace the link by "
                "the file itself"
            )
        try:
            mode = os.stat(target).st_mode
        except OSError:
            return f"{file}: a broken symbolic link (to '{target}'); replace it by the file itself"
    if not stat.S_ISREG(mode):
        kind = FILE_KINDS.get(stat.S_IFMT(mode), "special file")
        return f"{file}: a {kind}, not a regular file; replace it by the file LeRobot wrote"
    return None


def checkpoint_file_problems(folder: Path) -> list[str]:
    """A problem for each file a loader would open that is not a regular file inside `folder`.

    The files: config.json, model.safetensors, the processor JSONs and every `state_file` they name.
    Absent files are left to the checks that need them.
    """
    problems = []
    for name in (CONFIG_NAME, SAFETENSORS_SINGLE_FILE, PREPROCESSOR_FILE, POSTPROCESSOR_FILE):
        problem = file_problem(folder, name)
        if problem:
            problems.append(problem)
        elif name in (PREPROCESSOR_FILE, POSTPROCESSOR_FILE) and (folder / name).exists():
            data, _ = read_json(folder / name)
            steps = data.get("steps") if isinstance(data, dict) else None
            for step in steps if isinstance(steps, list) else []:
                state_file = step.get("state_file") if isinstance(step, dict) else None
                if is_plain_safetensors_name(state_file):
                    problem = file_problem(folder, state_file)
                    problems.extend([problem] if problem else [])
    return problems


def check_latent_action_dir(path: Path) -> None:
    """Raise a clear error unless `path` holds a latent_action policy checkpoint."""
    problems = checkpoint_file_problems(path)
    if problems:
        raise CheckpointError(path, problems)
    config_file = path / CONFIG_NAME
    if not config_file.is_file():
        raise ValueError(
            f"'{path}' is not a LeRobot policy checkpoint: it has no {CONFIG_NAME}. "
            "Point at the `pretrained_model` folder written by lerobot-train or lerobot-latent-train."
        )
    data, problem = read_json(config_file)
    if problem:
        raise CheckpointError(path, [problem])
    policy_type = data.get("type") if isinstance(data, dict) else None
    if policy_type != "latent_action":
        raise ValueError(
            f"'{path}' holds a '{policy_type}' policy, not a latent_action checkpoint. "
            "Train one with `lerobot-latent-train` or `lerobot-train --policy.type=latent_action`."
        )


def read_json(file: Path) -> tuple[Any, str | None]:
    """The parsed JSON of `file`, or a problem saying why it cannot be read."""
    try:
        return json.loads(file.read_text()), None
    except FileNotFoundError:
        return None, f"{file}: missing"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        return None, f"{file}: not readable JSON ({error})"
    except RecursionError:
        return None, f"{file}: not readable JSON (nested too deeply); replace it by the file LeRobot wrote"


def root_cause(error: BaseException) -> BaseException:
    """The innermost cause of a chained exception (draccus wraps a field's own error in its own)."""
    while error.__cause__ is not None or error.__context__ is not None:
        error = error.__cause__ or error.__context__
    return error
