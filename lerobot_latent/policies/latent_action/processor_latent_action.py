"""Pre- and post-processing pipelines of the `latent_action` policy, built from LeRobot's processor steps.

Preprocessor: `operator_input` (the operator's input from `observation.robot_state` onto
`observation.latent`/`observation.buttons`, LeRobot 0.4.4's path, see `foundations.operator_input`) →
rename → add batch dim → device → normalize (state and action; the latent passes through).
Postprocessor: unnormalize → `latent_action_safety` (non-finite rows → zero, clip to action limits) → CPU.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyActionProcessorStep,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import (
    ACTION,
    POLICY_POSTPROCESSOR_DEFAULT_NAME,
    POLICY_PREPROCESSOR_DEFAULT_NAME,
)

from lerobot_latent.foundations.operator_input import OperatorInputStep
from lerobot_latent.policies.latent_action.configuration_latent_action import LatentActionConfig


@dataclass
@ProcessorStepRegistry.register(name="latent_action_safety")
class LatentActionSafetyStep(PolicyActionProcessorStep):
    """Final guard on commands: rows with any non-finite entry become zero, then clip to the limits.

    Args:
        action_min: Lowest allowed value per action dimension (action units).
        action_max: Highest allowed value per action dimension (action units).
    """

    action_min: list[float] = field(default_factory=list)
    action_max: list[float] = field(default_factory=list)
    _limits: dict[np.dtype, tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if len(self.action_min) != len(self.action_max) or not self.action_min:
            raise ValueError(
                f"latent_action_safety needs one limit per action dimension, got {len(self.action_min)} "
                f"action_min and {len(self.action_max)} action_max values."
            )
        if not all(math.isfinite(v) for v in [*self.action_min, *self.action_max]):
            raise ValueError(
                f"latent_action_safety limits must be finite, got action_min={list(self.action_min)}, "
                f"action_max={list(self.action_max)}."
            )
        above = [
            i for i, (lo, hi) in enumerate(zip(self.action_min, self.action_max, strict=True)) if lo > hi
        ]
        if above:
            raise ValueError(f"latent_action_safety: action_min > action_max at dimensions {above}.")

    def action(self, action: PolicyAction) -> PolicyAction:
        if action.shape[-1] != len(self.action_min):
            raise ValueError(
                f"latent_action_safety has limits for {len(self.action_min)} action dimensions, "
                f"got actions of shape {tuple(action.shape)}."
            )
        # In NumPy: a handful of tiny operations, each far cheaper than a torch call.
        values = action.detach().cpu()
        array = (values.float() if values.dtype == torch.bfloat16 else values).numpy()
        low, high = self._limits_as(array.dtype)
        safe = np.where(np.isfinite(array).all(axis=-1, keepdims=True), array, array.dtype.type(0))
        np.maximum(safe, low, out=safe)
        np.minimum(safe, high, out=safe)
        return torch.from_numpy(safe).to(device=action.device, dtype=action.dtype)

    def _limits_as(self, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
        """The limits as arrays of the action's dtype (converted once per dtype)."""
        if dtype not in self._limits:
            self._limits[dtype] = (np.asarray(self.action_min, dtype), np.asarray(self.action_max, dtype))
        return self._limits[dtype]

    def get_config(self) -> dict[str, Any]:
        return {"action_min": list(self.action_min), "action_max": list(self.action_max)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def action_limits(
    config: LatentActionConfig, dataset_stats: dict[str, dict[str, Any]] | None
) -> tuple[list[float], list[float]]:
    """The configured action limits, falling back to the demonstrated range in the dataset statistics."""
    stats = (dataset_stats or {}).get(ACTION, {})
    limits = []
    for name, configured in (("min", config.action_min), ("max", config.action_max)):
        if configured is not None:
            limits.append([float(v) for v in configured])
        elif name in stats:
            limits.append([float(v) for v in torch.as_tensor(stats[name]).flatten()])
        else:
            raise ValueError(
                f"No action limits: set --policy.action_{name} or provide dataset statistics with "
                f"'{ACTION}.{name}'."
            )
    return limits[0], limits[1]


def make_latent_action_pre_post_processors(
    config: LatentActionConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the policy's processors; `dataset_stats` supplies normalization and default action limits."""
    action_min, action_max = action_limits(config, dataset_stats)
    input_steps = [
        OperatorInputStep(),
        RenameObservationsProcessorStep(rename_map={}),
        AddBatchDimensionProcessorStep(),
        DeviceProcessorStep(device=config.device),
        NormalizerProcessorStep(
            features={**config.input_features, **config.output_features},
            norm_map=config.normalization_mapping,
            stats=dataset_stats,
            device=config.device,
        ),
    ]
    output_steps = [
        UnnormalizerProcessorStep(
            features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
        ),
        LatentActionSafetyStep(action_min=action_min, action_max=action_max),
        DeviceProcessorStep(device="cpu"),
    ]
    return (
        PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
            steps=input_steps, name=POLICY_PREPROCESSOR_DEFAULT_NAME
        ),
        PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=output_steps,
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )


def unnormalize_action(postprocessor: PolicyProcessorPipeline, action: torch.Tensor) -> torch.Tensor:
    """Actions back in dataset units, with the postprocessor's unnormalizer only (no safety clipping)."""
    unnormalize = PolicyProcessorPipeline(
        steps=[postprocessor.steps[0]],
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return unnormalize(action)


def probe_affine(
    function: Callable[[torch.Tensor], torch.Tensor], dim: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension `(scale, offset)`, in float64, of a map that is affine per dimension (every LeRobot
    (un)normalization mode is), probed at 0 and 1: `function(x) = scale * x + offset`."""
    values = function(torch.stack([torch.zeros(dim), torch.ones(dim)])).detach().double()
    return values[1] - values[0], values[0]


def normalization_affines(
    config: Any, dataset_stats: dict, keys: tuple[str, ...] = ()
) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """The policy's normalization of `dataset_stats` as per-dimension float64 `(scale, offset)`
    (normalized = scale * value + offset), for each observation key of `keys` and for the action."""
    normalizer = NormalizerProcessorStep(
        features={**config.input_features, **config.output_features},
        norm_map=config.normalization_mapping,
        stats=dataset_stats,
    )
    affines = {
        key: probe_affine(
            lambda x, key=key: normalizer._normalize_observation({key: x}, inverse=False)[key],
            config.input_features[key].shape[0],
        )
        for key in keys
    }
    affines[ACTION] = probe_affine(
        lambda x: normalizer._normalize_action(x, inverse=False), config.action_dim
    )
    return affines
