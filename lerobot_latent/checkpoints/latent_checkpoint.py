"""Opening a latent_action checkpoint (local folder or Hub repo): our checks, then LeRobot's loaders."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import (
    batch_to_transition,
    policy_action_to_transition,
    transition_to_batch,
    transition_to_policy_action,
)
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_latent.checkpoints.validation import validate_checkpoint
from lerobot_latent.foundations.checkpoint_files import check_latent_action_dir, resolve_checkpoint_dir
from lerobot_latent.policies.latent_action import LatentActionPolicy

__all__ = ["LatentCheckpoint", "check_latent_action_dir", "load_checkpoint", "resolve_checkpoint_dir"]


@dataclass
class LatentCheckpoint:
    """A loaded latent_action policy with its pre- and post-processors."""

    path: Path
    policy: LatentActionPolicy
    preprocessor: PolicyProcessorPipeline
    postprocessor: PolicyProcessorPipeline


def load_checkpoint(path_or_repo_id: str | Path) -> LatentCheckpoint:
    """Load policy and processors as LeRobot's `lerobot-eval` would, after checking every file.

    `validate_checkpoint` runs first: a processor step outside the allowlist (or naming a class to
    import), non-finite weights, statistics or limits, or shapes that disagree with the config are
    refused before LeRobot parses anything.
    """
    path = resolve_checkpoint_dir(path_or_repo_id)
    check_latent_action_dir(path)
    validate_checkpoint(path)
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
