"""`SafeLoadingPolicy`: LeRobot's `from_pretrained`, after refusing processor JSONs that name code."""

from __future__ import annotations

from pathlib import Path

import torch
from huggingface_hub import hf_hub_download
from huggingface_hub.constants import SAFETENSORS_SINGLE_FILE
from safetensors import safe_open

from lerobot_latent.foundations.checkpoint_files import CheckpointError, refuse_unsafe_processors
from lerobot_latent.foundations.policy_config import load_policy_config

#: The Hub arguments of `PreTrainedPolicy.from_pretrained` that its config load takes too.
HUB_ARGUMENTS = (
    "force_download",
    "resume_download",
    "proxies",
    "token",
    "cache_dir",
    "local_files_only",
    "revision",
)

#: The safetensors header's name of each torch dtype.
SAFETENSORS_DTYPES = {
    torch.float64: "F64",
    torch.float32: "F32",
    torch.float16: "F16",
    torch.bfloat16: "BF16",
    torch.int64: "I64",
    torch.int32: "I32",
    torch.int16: "I16",
    torch.int8: "I8",
    torch.uint8: "U8",
    torch.bool: "BOOL",
}


class SafeLoadingPolicy:
    """Mixin for the project's policy classes (put it before `PreTrainedPolicy` in the bases).

    The config, when not given, is loaded by `load_policy_config` (LeRobot's own load leaks a temporary
    file). LeRobot's CLIs load the policy before its processors, so checking the processor JSONs here stops
    `lerobot-eval` and `lerobot-record` on a checkpoint whose processor would import a class, or whose
    postprocessor lacks the safety step (see the README, "Loading shared checkpoints"). LeRobot copies
    the weights into the model's tensors, converting dtypes and skipping unknown or missing names
    (`strict=False`): a weight file that does not match the model exactly is refused too.
    """

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, **kwargs):
        refuse_unsafe_processors(pretrained_name_or_path)
        if kwargs.get("config") is None:  # LeRobot's own config load leaks a temporary file
            hub = {key: kwargs[key] for key in HUB_ARGUMENTS if key in kwargs}
            kwargs["config"] = load_policy_config(pretrained_name_or_path, **hub)
        policy = super().from_pretrained(pretrained_name_or_path, **kwargs)
        path = Path(pretrained_name_or_path)
        if path.is_dir():
            weights = path / SAFETENSORS_SINGLE_FILE
        else:
            weights = Path(
                hf_hub_download(
                    repo_id=str(pretrained_name_or_path),
                    filename=SAFETENSORS_SINGLE_FILE,
                    revision=kwargs.get("revision"),
                    cache_dir=kwargs.get("cache_dir"),
                    local_files_only=True,  # `super().from_pretrained` has just downloaded it
                )
            )
        problems = weight_file_problems(weights, policy.state_dict())
        if problems:
            raise CheckpointError(path, problems)
        return policy


def weight_file_problems(file: Path, expected: dict[str, torch.Tensor]) -> list[str]:
    """Each tensor of the safetensors `file` (its header only) that is not in `expected` with the same
    dtype and shape, and each name of `expected` the file lacks."""
    with safe_open(file, framework="pt") as weights:
        header = {name: weights.get_slice(name) for name in weights.keys()}  # noqa: SIM118
        found = {name: (piece.get_dtype(), tuple(piece.get_shape())) for name, piece in header.items()}
    problems = [f"{file}: {name}: missing" for name in sorted(set(expected) - set(found))]
    for name, (dtype, shape) in sorted(found.items()):
        if name not in expected:
            problems.append(f"{file}: {name}: not a tensor of this policy")
            continue
        want_dtype, want_shape = SAFETENSORS_DTYPES.get(expected[name].dtype), tuple(expected[name].shape)
        if dtype != want_dtype or shape != want_shape:
            problems.append(f"{file}: {name}: {dtype} {shape}, the policy's is {want_dtype} {want_shape}")
    return problems
