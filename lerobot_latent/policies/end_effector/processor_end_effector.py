"""Pre- and post-processors of the `end_effector` and `shared_autonomy` interfaces, built from LeRobot's
processor steps.

Preprocessor: `operator_input` (first: moves LeRobot 0.4.4's `observation.robot_state` carrier onto
`observation.latent` / `observation.buttons`) → `rename_observations_processor` → `to_batch_processor` →
`device_processor`. There is no normalizer: the interfaces work in physical units.
Postprocessor: `latent_action_safety` (rows with a non-finite entry → zero, then clip to the joint-velocity
and gripper limits) → `device_processor` (CPU).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_latent.foundations.operator_input import OperatorInputStep
from lerobot_latent.policies.end_effector.configuration_end_effector import EndEffectorConfig
from lerobot_latent.policies.latent_action.processor_latent_action import LatentActionSafetyStep

#: Registry names of the steps the interface processors save (for checkpoint-loading allowlists).
PROCESSOR_STEP_NAMES = (
    "operator_input",
    "rename_observations_processor",
    "to_batch_processor",
    "device_processor",
    "latent_action_safety",
)


def interface_action_limits(
    n_joints: int, has_gripper: bool, max_joint_velocity: float
) -> tuple[list[float], list[float]]:
    """Per-entry bounds of an interface's action: the joint velocities, then the gripper button."""
    high = [max_joint_velocity] * n_joints + ([1.0] if has_gripper else [])
    return [-value for value in high], high


def make_interface_pre_post_processors(
    device: str | None, action_min: list[float], action_max: list[float]
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The processors of an interface policy (see the module docstring)."""
    preprocessor = PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
        steps=[
            OperatorInputStep(),
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            DeviceProcessorStep(device=device or "cpu"),
        ],
        name=POLICY_PREPROCESSOR_DEFAULT_NAME,
    )
    postprocessor = PolicyProcessorPipeline[PolicyAction, PolicyAction](
        steps=[
            LatentActionSafetyStep(action_min=action_min, action_max=action_max),
            DeviceProcessorStep(device="cpu"),
        ],
        name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return preprocessor, postprocessor


def make_end_effector_pre_post_processors(
    config: EndEffectorConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """`operator_input` → rename → batch → device; `latent_action_safety` (joint-velocity limits) → CPU.

    `dataset_stats` is accepted for LeRobot's factory and unused: the interface works in physical units.
    """
    config.validate_features()
    low, high = interface_action_limits(config.n_joints, config.has_gripper, config.max_joint_velocity)
    return make_interface_pre_post_processors(config.device, low, high)
