"""The processor steps a checkpoint of this project may name, checked before LeRobot parses its JSON.

LeRobot's `PolicyProcessorPipeline.from_pretrained` builds each step of `policy_preprocessor.json` and
`policy_postprocessor.json` either from the step registry (`"registry_name"`) or by importing whatever
dotted path a `"class"` entry names, before it checks the type: a shared checkpoint whose step names
`subprocess.Popen` runs a command. Our loaders therefore accept only steps referenced by
`registry_name` from this allowlist, and never import anything a checkpoint names.

Every pipeline of the project is built from the steps below. An interface policy that adds a step
registers its name here, with the project module that defines it:

    from lerobot_latent.foundations.processor_allowlist import allow_processor_step
    allow_processor_step("my_step", "lerobot_latent.policies.my_policy.processor_my_policy")
"""

from __future__ import annotations

import importlib
from pathlib import PurePosixPath
from typing import Any

from lerobot.processor import ProcessorStepRegistry

#: registry_name → the trusted module (LeRobot's or ours) whose import registers the step.
ALLOWED_PROCESSOR_STEPS: dict[str, str] = {
    # LeRobot's steps used by our pipelines (and overridden by name by `lerobot-eval`).
    "rename_observations_processor": "lerobot.processor.rename_processor",
    "to_batch_processor": "lerobot.processor.batch_processor",
    "device_processor": "lerobot.processor.device_processor",
    "normalizer_processor": "lerobot.processor.normalize_processor",
    "unnormalizer_processor": "lerobot.processor.normalize_processor",
    # The project's steps.
    "latent_action_safety": "lerobot_latent.policies.latent_action.processor_latent_action",
    "operator_input": "lerobot_latent.foundations.operator_input",
}

#: Keys a step entry of a processor JSON may have (LeRobot writes exactly these).
STEP_KEYS = {"registry_name", "config", "state_file"}


def allow_processor_step(registry_name: str, module: str) -> None:
    """Allow checkpoints to use the step registered as `registry_name` by the project module `module`."""
    known = ALLOWED_PROCESSOR_STEPS.get(registry_name)
    if known is not None and known != module:
        raise ValueError(f"Processor step '{registry_name}' is already allowed, from '{known}'.")
    ALLOWED_PROCESSOR_STEPS[registry_name] = module


def ensure_registered(registry_name: str) -> None:
    """Import the trusted module of an allowed step if LeRobot's registry does not have it yet."""
    if registry_name not in ProcessorStepRegistry.list():
        importlib.import_module(ALLOWED_PROCESSOR_STEPS[registry_name])


def step_problems(step: Any, index: int) -> list[str]:
    """Why step entry number `index` of a processor JSON is refused (empty if it is allowed)."""
    if not isinstance(step, dict):
        return [f"step {index} is a {type(step).__name__}, not an object"]
    if "class" in step:
        return [
            f"step {index} names the class '{step['class']}' to import; only registered steps "
            f'("registry_name") from the allowlist are loaded, never imported code'
        ]
    name = step.get("registry_name")
    if name not in ALLOWED_PROCESSOR_STEPS:
        allowed = ", ".join(sorted(ALLOWED_PROCESSOR_STEPS))
        return [f"step {index} ('{name}') is not an allowed processor step (allowed: {allowed})"]
    problems = []
    extra = sorted(set(step) - STEP_KEYS)
    if extra:
        problems.append(f"step {index} ('{name}') has unexpected keys {extra}")
    if not isinstance(step.get("config", {}), dict):
        problems.append(f"step {index} ('{name}') has a 'config' that is not an object")
    state_file = step.get("state_file")
    if state_file is not None and not is_plain_safetensors_name(state_file):
        problems.append(
            f"step {index} ('{name}') has state_file '{state_file}': it must be a .safetensors file "
            "next to the JSON (no folders)"
        )
    return problems


def is_plain_safetensors_name(name: Any) -> bool:
    """A file name in the checkpoint folder itself, ending in .safetensors."""
    if not isinstance(name, str):
        return False
    path = PurePosixPath(name)
    return len(path.parts) == 1 and "\\" not in name and name.endswith(".safetensors") and name[0] != "."


def processor_problems(data: Any) -> list[str]:
    """Why a parsed processor JSON is refused: its structure and every step (empty if it is allowed)."""
    if not isinstance(data, dict) or not isinstance(data.get("steps"), list):
        return ["it is not a processor pipeline (an object with a 'steps' list)"]
    problems = []
    for index, step in enumerate(data["steps"]):
        problems.extend(step_problems(step, index))
    return problems


def safety_step_problems(steps: list) -> list[str]:
    """Why a postprocessor's steps leave commands unsafe: no `latent_action_safety`, or one before the
    (last) unnormalizer, which would clip normalized values instead of commands (empty if safe)."""
    names = [step.get("registry_name") if isinstance(step, dict) else None for step in steps]
    safety = [i for i, name in enumerate(names) if name == "latent_action_safety"]
    fix = (
        "restore it after the unnormalizer, as the policy's make_*_pre_post_processors saves it, or "
        "re-save the checkpoint (lerobot-latent-train, lerobot-latent-make-interface)"
    )
    if not safety:
        return [
            "steps: no 'latent_action_safety' step, so commands would not be clipped to the action limits "
            f"nor non-finite ones zeroed; {fix}"
        ]
    unnormalizer = max((i for i, name in enumerate(names) if name == "unnormalizer_processor"), default=-1)
    if safety[-1] < unnormalizer:
        return [
            f"steps: 'latent_action_safety' (step {safety[-1]}) must come after the unnormalizer (step "
            f"{unnormalizer}); {fix}"
        ]
    return []
