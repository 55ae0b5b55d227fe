"""Checkpoints: the checks our loaders run before LeRobot's, loading a latent_action checkpoint, and the
CLIs that check one (`lerobot-latent-check-checkpoint`) and make an interface's
(`lerobot-latent-make-interface`)."""

from lerobot_latent.checkpoints.validation import (
    checkpoint_problems,
    parse_policy_config,
    validate_checkpoint,
)
from lerobot_latent.foundations.checkpoint_files import CheckpointError, resolve_checkpoint_dir
from lerobot_latent.foundations.processor_allowlist import ALLOWED_PROCESSOR_STEPS, allow_processor_step

__all__ = [
    "ALLOWED_PROCESSOR_STEPS",
    "CheckpointError",
    "allow_processor_step",
    "checkpoint_problems",
    "parse_policy_config",
    "resolve_checkpoint_dir",
    "validate_checkpoint",
]
