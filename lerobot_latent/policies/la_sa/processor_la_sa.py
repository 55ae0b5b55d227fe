"""Pre- and post-processors of the `la_sa` policy: the `latent_action` ones.

Preprocessor: `operator_input` → rename → batch → device → normalize (the state, the goals' key and the
action; the latent and the belief, which have no statistics, pass through). Postprocessor: unnormalize →
`latent_action_safety` (non-finite rows → zero, clip to the action limits) → CPU. The belief is not a
processor step: it is the policy's per-episode state (`tracking.GoalTracker`), cleared by `reset()`.
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from lerobot_latent.policies.la_sa.configuration_la_sa import LaSaConfig
from lerobot_latent.policies.latent_action.processor_latent_action import (
    make_latent_action_pre_post_processors,
)


def make_la_sa_pre_post_processors(
    config: LaSaConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The `latent_action` processors (module docstring); `dataset_stats` gives the normalization and the
    default action limits."""
    return make_latent_action_pre_post_processors(config, dataset_stats)
