"""Checking a checkpoint folder before anything parses it: processor steps, numbers, shapes and limits.

`checkpoint_problems(path)` reads the files as data only (JSON and safetensors, never pickles, never a
class a file names) and returns every problem as `"<file>: <field>: <reason>"`. `validate_checkpoint`
raises them together; our loaders call it before LeRobot's, and `lerobot-latent-check-checkpoint`
prints them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import torch
from huggingface_hub.constants import CONFIG_NAME, SAFETENSORS_SINGLE_FILE
from lerobot.configs.policies import PreTrainedConfig
from lerobot.processor import DeviceProcessorStep
from lerobot.utils.constants import ACTION
from safetensors import SafetensorError
from safetensors.torch import load_file

from lerobot_latent.foundations.checkpoint_files import (
    POSTPROCESSOR_FILE,
    PREPROCESSOR_FILE,
    CheckpointError,
    checkpoint_file_problems,
    read_json,
    root_cause,
)
from lerobot_latent.foundations.policy_config import load_policy_config
from lerobot_latent.foundations.processor_allowlist import (
    ensure_registered,
    processor_problems,
    safety_step_problems,
)
from lerobot_latent.policies.latent_action import LatentActionPolicy
from lerobot_latent.policies.latent_action.guard import GuardModel, guard_problems

#: The statistics each LeRobot normalization mode reads.
REQUIRED_STATS = {
    "MEAN_STD": ("mean", "std"),
    "MIN_MAX": ("min", "max"),
    "QUANTILES": ("q01", "q99"),
    "QUANTILE10": ("q10", "q90"),
    "IDENTITY": (),
}

#: The statistics LeRobot writes per feature (each of the feature's shape), and the sample count.
FEATURE_STATS = ("mean", "std", "min", "max", "q01", "q10", "q50", "q90", "q99")

#: The spread of each normalization mode: the denominator LeRobot divides by (less `eps`).
SPREAD = {
    "MEAN_STD": ("std", None),
    "MIN_MAX": ("max", "min"),
    "QUANTILES": ("q99", "q01"),
    "QUANTILE10": ("q90", "q10"),
}

#: The largest `eps` of an (un)normalizer step still "small" (LeRobot's default is 1e-8).
MAX_EPS = 1e-4


def parse_policy_config(path: Path, cli_overrides: list[str] | None = None) -> PreTrainedConfig:
    """`load_policy_config` (LeRobot's `PreTrainedConfig.from_pretrained`), with the field's own error
    (naming the file) on bad values."""
    try:
        return load_policy_config(path, cli_overrides=cli_overrides or [])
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
    name, config = step["registry_name"], step.get("config", {})
    problems = eps_problems(file, name, config)
    tensors, tensor_problems = non_finite_tensors(folder / state_file)
    problems.extend(tensor_problems)
    if not tensors:
        return problems
    features, norm_map = config.get("features", {}), config.get("norm_map", {})
    problems.extend(state_tensor_problems(folder / state_file, tensors, features, shapes))
    for key in keys:
        feature_type = features.get(key, {}).get("type") if isinstance(features.get(key), dict) else None
        mode = norm_map.get(feature_type, "IDENTITY") if isinstance(norm_map, dict) else None
        if feature_type is None:
            problems.append(f"{file}: {name}.features: no entry for '{key}'")
            continue
        if mode not in REQUIRED_STATS:
            problems.append(f"{file}: {name}.norm_map: unknown mode {mode!r} for '{key}'")
            continue
        missing = [stat for stat in REQUIRED_STATS[mode] if f"{key}.{stat}" not in tensors]
        for stat in missing:
            problems.append(f"{folder / state_file}: {key}.{stat}: missing ({mode} normalization)")
        misshapen = [
            stat
            for stat in REQUIRED_STATS[mode]
            if stat not in missing and tuple(tensors[f"{key}.{stat}"].shape) != shapes[key]
        ]
        if mode in SPREAD and not missing and not misshapen:
            problems.extend(spread_problems(folder / state_file, tensors, key, mode, name))
    return problems


def eps_problems(file: Path, name: str, config: dict) -> list[str]:
    """The `eps` of an (un)normalizer step: a small positive number (it is added to every denominator)."""
    eps = config.get("eps", 1e-8)
    if isinstance(eps, int | float) and not isinstance(eps, bool) and 0 < eps <= MAX_EPS:
        return []
    return [
        f"{file}: {name}.eps: must be a small positive number (0 < eps <= {MAX_EPS}; LeRobot writes "
        f"1e-08), got {eps!r}"
    ]


def state_tensor_problems(
    file: Path, tensors: dict[str, torch.Tensor], features: Any, shapes: dict[str, tuple]
) -> list[str]:
    """Every statistics tensor float32 (what LeRobot writes and computes in), and a feature's of its
    shape: the policy config's (`shapes`) for the policy's features, else the step's `features` entry."""
    problems = []
    features = features if isinstance(features, dict) else {}
    for flat_key, tensor in sorted(tensors.items()):
        if tensor.dtype != torch.float32:
            problems.append(f"{file}: {flat_key}: dtype {tensor.dtype}, statistics are torch.float32")
        key, _, stat = flat_key.rpartition(".")
        feature = features.get(key)
        shape = feature.get("shape") if isinstance(feature, dict) else None
        if not isinstance(shape, list) or stat not in (*FEATURE_STATS, "count"):
            if isinstance(shape, list):
                known = ", ".join((*FEATURE_STATS, "count"))
                problems.append(f"{file}: {flat_key}: not a statistic LeRobot writes ({known})")
            continue
        expected = (1,) if stat == "count" else shapes.get(key, tuple(shape))
        if tuple(tensor.shape) != expected:
            problems.append(f"{file}: {flat_key}: shape {tuple(tensor.shape)}, the feature gives {expected}")
    return problems


def spread_problems(
    file: Path, tensors: dict[str, torch.Tensor], key: str, mode: str, name: str
) -> list[str]:
    """The denominator of `key`'s normalization: positive for the normalizer (a zero one amplifies any
    deviation by 1/eps), non-negative for the unnormalizer (a negative one flips the commands)."""
    high, low = SPREAD[mode]
    spread = tensors[f"{key}.{high}"].double() - (0 if low is None else tensors[f"{key}.{low}"].double())
    what = high if low is None else f"{high} - {low}"
    bad = (spread <= 0) if name == "normalizer_processor" else (spread < 0)
    if not bool(bad.any()):
        return []
    sign = "positive" if name == "normalizer_processor" else "non-negative"
    dims = [int(i) for i in torch.nonzero(bad).flatten()]
    return [
        f"{file}: {key}.{what}: must be {sign} ({mode} normalization), not at dimensions {dims}; recompute "
        "the statistics from the dataset (lerobot-latent-train) or drop the constant dimension"
    ]


def device_problems(file: Path, steps: list[dict]) -> list[str]:
    """Every `device_processor` step: a device this machine has, a float dtype LeRobot knows."""
    problems = []
    for index, step in enumerate(steps):
        if step.get("registry_name") != "device_processor":
            continue
        config = step.get("config", {})
        device, float_dtype = config.get("device", "cpu"), config.get("float_dtype")
        problem = device_problem(device)
        if problem:
            problems.append(f"{file}: step {index} device_processor.device: {problem}")
        if float_dtype is not None and float_dtype not in DeviceProcessorStep.DTYPE_MAPPING:
            known = ", ".join(DeviceProcessorStep.DTYPE_MAPPING)
            problems.append(
                f"{file}: step {index} device_processor.float_dtype: {float_dtype!r} is not one of {known} "
                "(or null)"
            )
    return problems


def device_problem(device: Any) -> str | None:
    """Why LeRobot's device step could not use `device` on this machine (None: it can)."""
    if not isinstance(device, str):
        return f"must be a device name such as 'cpu', got {device!r}"
    try:
        parsed = torch.device(device)
    except (RuntimeError, ValueError):
        return f"'{device}' is not a torch device; set it to 'cpu'"
    available = {
        "cpu": True,
        "cuda": torch.cuda.is_available() and (parsed.index or 0) < torch.cuda.device_count(),
        "mps": torch.backends.mps.is_available() and device == "mps",
    }
    if not available.get(parsed.type, False):
        return f"'{device}' is not available on this machine; set it to 'cpu'"
    return None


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
    problems.extend(f"{post_file}: {problem}" for problem in safety_step_problems(post_steps))
    if safety is not None:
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
            if weights[name].dtype != expected[name].dtype:
                problems.append(
                    f"{weights_file}: {name}: dtype {weights[name].dtype}, the model's is "
                    f"{expected[name].dtype}"
                )
        problems.extend(guard_weight_problems(weights_file, weights, expected, config))
        scale = weights.get("model.latent_scale")
        if scale is not None and scale.is_floating_point() and bool((scale <= 0).any()):
            problems.append(
                f"{weights_file}: model.latent_scale: must be positive (the stick's calibration), got "
                f"{scale.tolist()}; recalibrate with lerobot-latent-align or retrain"
            )
    return problems


def guard_weight_problems(
    file: Path, weights: dict[str, torch.Tensor], expected: dict[str, torch.Tensor], config
) -> list[str]:
    """A guard (`--policy.guard`) that cannot run: never fitted, or a malformed familiarity model."""
    if config.guard == "off":
        return []
    model = GuardModel(config)
    for name, buffer in model.named_buffers():
        stored = weights.get(f"guard_model.{name}")
        if stored is None or stored.shape != buffer.shape or stored.dtype != buffer.dtype:
            return []  # reported above as missing or misshapen
        buffer.copy_(stored)
    return [f"{file}: {problem}" for problem in guard_problems(model, config)]


def checkpoint_problems(path: Path) -> list[str]:
    """Every problem of the checkpoint folder `path` (empty: our loaders accept it)."""
    problems = checkpoint_file_problems(path)
    if problems:
        return problems  # never open a FIFO, a device or a link out of the folder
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
    problems = [
        problem
        for name in (PREPROCESSOR_FILE, POSTPROCESSOR_FILE)
        for problem in device_problems(path / name, processors[name]["steps"])
    ]
    return problems + latent_action_problems(
        path, config, processors[PREPROCESSOR_FILE], processors[POSTPROCESSOR_FILE]
    )


def validate_checkpoint(path: Path) -> None:
    """Raise `CheckpointError` listing every problem, unless our loaders may open the folder `path`."""
    problems = checkpoint_problems(path)
    if problems:
        raise CheckpointError(path, problems)
