"""What every study shares around its own work: the `--quick` sizes and size checks of its settings,
and the files it writes (`results.json`, `results.md`, `trials.json`, `run.json`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def apply_quick(settings: Any, sizes: dict[str, Any]) -> None:
    """`--quick=true`: set each of `sizes` on `settings` where the field is still at its default."""
    defaults = type(settings)()
    for name, value in sizes.items():
        if getattr(settings, name) == getattr(defaults, name):
            setattr(settings, name, value)


def require_at_least(flag: str, settings: Any, names: tuple[str, ...], minimum: int = 1) -> None:
    """Refuse a setting below `minimum`, naming its flag (`--<flag>.<name>`)."""
    for name in names:
        if getattr(settings, name) < minimum:
            raise ValueError(f"--{flag}.{name} must be at least {minimum}, got {getattr(settings, name)}.")


def operator_label(operator: Any) -> str:
    """The operator as a study's header names it: its type, and `noise-free` or the fixed β if set."""
    label = operator.type
    if getattr(operator, "noise_free", False):
        label += ", noise-free"
    if getattr(operator, "fixed_beta", None) is not None:
        label += f", β = {operator.fixed_beta:g}"
    return label


def write_study_outputs(output_dir: Path, results: dict, markdown: str, trials: dict, run: dict) -> None:
    """Write a study's `results.json`, `results.md`, `trials.json` (per-trial JSON) and `run.json`, and
    print the markdown."""
    (output_dir / "results.json").write_text(json.dumps(results, indent=2))
    (output_dir / "results.md").write_text(markdown)
    (output_dir / "trials.json").write_text(json.dumps(trials))
    (output_dir / "run.json").write_text(json.dumps(run, indent=2, default=str))
    print(markdown)
