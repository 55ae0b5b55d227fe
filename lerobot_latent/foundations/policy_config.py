"""`load_policy_config`: a policy's saved config, loaded as LeRobot 0.4.4 loads it, leaving no file behind.

LeRobot's `PreTrainedConfig.from_pretrained` (lerobot/configs/policies.py) finds the checkpoint's
`config.json` (a local folder or a Hub repo), parses it once to learn the config's class, writes the JSON
without its `type` into `tempfile.NamedTemporaryFile(delete=False, suffix=".json")` and parses that with
the CLI overrides. It never deletes the file: every load leaves a `tmp*.json` in the temp dir (thousands
after a study). `load_policy_config` does the same steps with the untyped copy in a temporary directory
that it removes, so each load in this project (the CLIs' `--policy.path`, checkpoint validation,
`SafeLoadingPolicy.from_pretrained` when no config is given, the expert's oracle, the studies' rollouts)
leaves the temp dir as it was. Use it instead of `PreTrainedConfig.from_pretrained`.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import draccus
from huggingface_hub import hf_hub_download
from huggingface_hub.constants import CONFIG_NAME
from huggingface_hub.errors import HfHubHTTPError
from lerobot.configs.policies import PreTrainedConfig


def load_policy_config(
    pretrained_name_or_path: str | Path,
    *,
    cli_overrides: Sequence[str] = (),
    force_download: bool = False,
    resume_download: bool | None = None,
    proxies: dict[Any, Any] | None = None,
    token: str | bool | None = None,
    cache_dir: str | Path | None = None,
    local_files_only: bool = False,
    revision: str | None = None,
) -> PreTrainedConfig:
    """`PreTrainedConfig.from_pretrained(pretrained_name_or_path, cli_overrides=..., ...)` without its
    leaked temporary file (see the module docstring); the arguments are LeRobot's."""
    model_id = str(pretrained_name_or_path)
    if Path(model_id).is_dir():
        config_file = Path(model_id) / CONFIG_NAME
        if not config_file.is_file():
            raise FileNotFoundError(f"{CONFIG_NAME} not found in {Path(model_id).resolve()}")
    else:
        try:
            config_file = Path(
                hf_hub_download(
                    repo_id=model_id,
                    filename=CONFIG_NAME,
                    revision=revision,
                    cache_dir=cache_dir,
                    force_download=force_download,
                    proxies=proxies,
                    resume_download=resume_download,
                    token=token,
                    local_files_only=local_files_only,
                )
            )
        except HfHubHTTPError as error:
            raise FileNotFoundError(
                f"{CONFIG_NAME} not found on the HuggingFace Hub in {model_id}"
            ) from error
    with draccus.config_type("json"):
        config_class = type(draccus.parse(PreTrainedConfig, config_file, args=[]))
    values = json.loads(config_file.read_text())
    values.pop("type")
    with tempfile.TemporaryDirectory(prefix="lerobot_latent_config_") as scratch:
        untyped = Path(scratch) / CONFIG_NAME
        untyped.write_text(json.dumps(values))
        with draccus.config_type("json"):
            return draccus.parse(config_class, untyped, args=list(cli_overrides))
