"""Checking a checkpoint folder before anything parses it: processor steps, numbers, shapes and limits.

`checkpoint_problems(path)` reads the files as data only (JSON and safetensors, never pickles, never a
class a file names) and returns every problem as `"<file>: <field>: <reason>"`. `validate_checkpoint`
raises them together; our loaders call it before LeRobot's, and `lerobot-latent-check-checkpoint`
prints them.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from huggingface_hub.constants import CONFIG_NAME, SAFETENSORS_SINGLE_FILE
from lerobot.configs.policies import PreTrainedConfig
from lerobot.utils.constants import (
    ACTION,
)
from safetensors import SafetensorError
from safetensors.torch import load_file

from lerobot_latent.foundations.checkpoint_files import (
    POSTPROCESSOR_FILE,
    PREPROCESSOR_FILE,
    CheckpointError,
    read_json,
    root_cause,
)
from lerobot_latent.foundations.processor_allowlist import ensure_registered, processor_problems
from lerobot_latent.policies.latent_action import LatentActionPolicy

#: The statistics each LeRobot normalization mode reads.
REQUIRED_STATS = {
    "MEAN_STD": ("mean", "std"),
    "MIN_MAX": ("min", "max"),
    "QUANTILES": ("q01", "q99"),
    "QUANTILE10": ("q10", "q90"),
    "IDENTITY": (),
}


def parse_policy_config(path: Path, cli_overrides: list[str] | None = None) -> PreTrainedConfig:
    """`PreTrainedConfig.from_pretrained`, with the field's own error (naming the file) on bad values."""
    try:
        return PreTrainedConfig.from_pretrained(path, cli_overrides=cli_overrides or [])
    except Exception as error:
        cause = root_cause(error)
        raise CheckpointError(path, [f"{path / CONFIG_NAME}: {cause}"]) from error


def non_finite_tensors(file: Path) -> tuple[dict[str, torch.Tensor], list[str]]:
    """The tensors of a safetensors file (no pickle) and a problem for each non-finite one."""
    try:
        tensors = load_file(file)
    except FileNotFoundError:
        return {}, [f"{file}: missing"]
    except (SafetensorError, OSError, ValueError) as error:
        return {}, [f"{file}: not a readable safetensors file ({error})"]
    problems = [
        f"{file}: {name}: {int((~torch.isfinite(t)).sum())} non-finite value(s)"
        for name, t in tensors.items()
        if t.is_floating_point() and not bool(torch.isfinite(t).all())
    ]
    return tensors, problems


def limit_problems(file: Path, step: dict, action_dim: int) -> list[str]:
    """Action limits of a `latent_action_safety` step: finite numbers, one per joint, min ≤ max."""
    config = step.get("config", {})
    problems, limits = [], {}
    for name in ("action_min", "action_max"):
        values = config.get(name)
        if not isinstance(values, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in values
        ):
            problems.append(f"{file}: latent_action_safety.{name}: must be a list of numbers, got {values!r}")
        elif len(values) != action_dim:
            problems.append(
                f"{file}: latent_action_safety.{name}: needs {action_dim} values (one per action "
                f"dimension), got {len(values)}"
            )
        elif not all(math.isfinite(v) for v in values):
            problems.append(f"{file}: latent_action_safety.{name}: non-finite value in {values}")
        else:
            limits[name] = values
    if len(limits) == 2:
        above = [i for i, (lo, hi) in enumerate(zip(*limits.values(), strict=True)) if lo > hi]
        if above:
            problems.append(f"{file}: latent_action_safety: action_min > action_max at dimensions {above}")
    return problems


def stats_problems(folder: Path, file: Path, step: dict, keys: list[str], shapes: dict) -> list[str]:
    """A (un)normalizer step's statistics: present for `keys`, finite, of the features' shapes."""
    if "stats" in step.get("config", {}):
        # LeRobot never writes statistics into the JSON; given there, they would replace the checked file.
        return [f"{file}: {step['registry_name']}.stats: statistics belong in the step's state_file"]
    state_file = step.get("state_file")
    if state_file is None:
        return [f"{file}: {step['registry_name']}: no state_file with the normalization statistics"]
    tensors, problems = non_finite_tensors(folder / state_file)
    if not tensors:
        return problems
    config = step.get("config", {})
    features, norm_map = config.get("features", {}), config.get("norm_map", {})
    for key in keys:
        feature_type = features.get(key, {}).get("type") if isinstance(features.get(key), dict) else None
        mode = norm_map.get(feature_type, "IDENTITY") if isinstance(norm_map, dict) else None
        if feature_type is None:
            problems.append(f"{file}: {step['registry_name']}.features: no entry for '{key}'")
            continue
        if mode not in REQUIRED_STATS:
            problems.append(f"{file}: {step['registry_name']}.norm_map: unknown mode {mode!r} for '{key}'")
            continue
        for stat in REQUIRED_STATS[mode]:
            tensor = tensors.get(f"{key}.{stat}")
            if tensor is None:
                problems.append(f"{folder / state_file}: {key}.{stat}: missing ({mode} normalization)")
            elif tuple(tensor.shape) != shapes[key]:
                problems.append(
                    f"{folder / state_file}: {key}.{stat}: shape {tuple(tensor.shape)}, the feature has "
                    f"{shapes[key]}"
                )
    return problems


def find_step(steps: list[dict], name: str) -> int | None:
    """Index of the first step registered as `name`, or None."""
    return next((i for i, step in enumerate(steps) if step.get("registry_name") == name), None)


def latent_action_problems(folder: Path, config, preprocessor: dict, postprocessor: dict) -> list[str]:
    """The latent_action specific checks: safety step and limits, statistics, weights' shapes."""
    problems = []
    try:
        expected = LatentActionPolicy(config).state_dict()
    except ValueError as error:
        return [f"{folder / CONFIG_NAME}: {error}"]
    shapes = {key: tuple(feature.shape) for key, feature in config.input_features.items()}
    shapes[ACTION] = (config.action_dim,)

    post_file, pre_file = folder / POSTPROCESSOR_FILE, folder / PREPROCESSOR_FILE
    post_steps = postprocessor["steps"]
    unnormalizer = find_step(post_steps, "unnormalizer_processor")
    safety = find_step(post_steps, "latent_action_safety")
    if safety is None:
        problems.append(
            f"{post_file}: steps: no 'latent_action_safety' step, so commands would not be clipped to the "
            "action limits nor non-finite ones zeroed"
        )
    else:
        if unnormalizer is None or unnormalizer > safety:
            problems.append(f"{post_file}: steps: 'latent_action_safety' must come after the unnormalizer")
        problems.extend(limit_problems(post_file, post_steps[safety], config.action_dim))
    if unnormalizer is None:
        problems.append(f"{post_file}: steps: no 'unnormalizer_processor' step")
    else:
        problems.extend(stats_problems(folder, post_file, post_steps[unnormalizer], [ACTION], shapes))
    normalizer = find_step(preprocessor["steps"], "normalizer_processor")
    if normalizer is None:
        problems.append(f"{pre_file}: steps: no 'normalizer_processor' step")
    else:
        step = preprocessor["steps"][normalizer]
        problems.extend(stats_problems(folder, pre_file, step, list(config.condition_keys), shapes))

    weights_file = folder / SAFETENSORS_SINGLE_FILE
    weights, weight_problems = non_finite_tensors(weights_file)
    problems.extend(weight_problems)
    if weights:
        for name in sorted(set(expected) - set(weights)):
            problems.append(f"{weights_file}: {name}: missing")
        for name in sorted(set(weights) - set(expected)):
            problems.append(f"{weights_file}: {name}: not a parameter of this {config.model} model")
        for name in sorted(set(weights) & set(expected)):
            if weights[name].shape != expected[name].shape:
                problems.append(
                    f"{weights_file}: {name}: shape {tuple(weights[name].shape)}, the config gives "
                    f"{tuple(expected[name].shape)}"
                )
    return problems


def checkpoint_problems(path: Path) -> list[str]:
    """Every problem of the checkpoint folder `path` (empty: our loaders accept it)."""
    config_file = path / CONFIG_NAME
    data, problem = read_json(config_file)
    if problem:
        return [problem]
    if not isinstance(data, dict) or data.get("type") != "latent_action":
        kind = data.get("type") if isinstance(data, dict) else type(data).__name__
        return [f"{config_file}: type: '{kind}', not a latent_action checkpoint"]
    problems, processors = [], {}
    for name in (PREPROCESSOR_FILE, POSTPROCESSOR_FILE):
        processor, problem = read_json(path / name)
        if problem:
            problems.append(problem)
            continue
        found = processor_problems(processor)
        problems.extend(f"{path / name}: {reason}" for reason in found)
        if not found:
            processors[name] = processor
    if problems:
        return problems  # never go on to parse a file with a refused step
    for processor in processors.values():
        for step in processor["steps"]:
            ensure_registered(step["registry_name"])
    try:
        config = parse_policy_config(path)
    except CheckpointError as error:
        return error.problems
    return latent_action_problems(path, config, processors[PREPROCESSOR_FILE], processors[POSTPROCESSOR_FILE])


def validate_checkpoint(path: Path) -> None:
    """Raise `CheckpointError` listing every problem, unless our loaders may open the folder `path`."""
    problems = checkpoint_problems(path)
    if problems:
        raise CheckpointError(path, problems)
