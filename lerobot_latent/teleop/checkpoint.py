"""Opening a latent_action checkpoint (local folder or Hub repo) with LeRobot's own loaders."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from huggingface_hub import snapshot_download
from huggingface_hub.constants import CONFIG_NAME
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import (
    batch_to_transition,
    policy_action_to_transition,
    transition_to_batch,
    transition_to_policy_action,
)
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_latent.policies.latent_action import LatentActionPolicy


@dataclass
class LatentCheckpoint:
    """A loaded latent_action policy with its pre- and post-processors."""

    path: Path
    policy: LatentActionPolicy
    preprocessor: PolicyProcessorPipeline
    postprocessor: PolicyProcessorPipeline


def resolve_checkpoint_dir(path_or_repo_id: str | Path) -> Path:
    """A local folder holding the checkpoint: `path_or_repo_id` itself, or a Hub snapshot of it."""
    path = Path(path_or_repo_id)
    if path.is_dir():
        return path
    if path.exists() or str(path_or_repo_id).startswith((".", "/")):
        raise FileNotFoundError(f"'{path_or_repo_id}' is not a checkpoint folder.")
    try:
        return Path(snapshot_download(repo_id=str(path_or_repo_id), repo_type="model"))
    except Exception as error:
        raise FileNotFoundError(
            f"'{path_or_repo_id}' is neither a local checkpoint folder nor a reachable Hub model repo "
            f"({type(error).__name__}). Pass the path of a `pretrained_model` folder."
        ) from error


def check_latent_action_dir(path: Path) -> None:
    """Raise a clear error unless `path` holds a latent_action policy checkpoint."""
    config_file = path / CONFIG_NAME
    if not config_file.is_file():
        raise ValueError(
            f"'{path}' is not a LeRobot policy checkpoint: it has no {CONFIG_NAME}. "
            "Point at the `pretrained_model` folder written by lerobot-train or lerobot-latent-train."
        )
    policy_type = json.loads(config_file.read_text()).get("type")
    if policy_type != "latent_action":
        raise ValueError(
            f"'{path}' holds a '{policy_type}' policy, not a latent_action checkpoint. "
            "Train one with `lerobot-latent-train` or `lerobot-train --policy.type=latent_action`."
        )


def load_checkpoint(path_or_repo_id: str | Path) -> LatentCheckpoint:
    """Load policy and processors exactly as LeRobot's `lerobot-eval` would."""
    path = resolve_checkpoint_dir(path_or_repo_id)
    check_latent_action_dir(path)
    policy = LatentActionPolicy.from_pretrained(path)
    policy.eval()
    preprocessor = PolicyProcessorPipeline.from_pretrained(
        path,
        config_filename=f"{POLICY_PREPROCESSOR_DEFAULT_NAME}.json",
        to_transition=batch_to_transition,
        to_output=transition_to_batch,
    )
    postprocessor = PolicyProcessorPipeline.from_pretrained(
        path,
        config_filename=f"{POLICY_POSTPROCESSOR_DEFAULT_NAME}.json",
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return LatentCheckpoint(path, policy, preprocessor, postprocessor)
