"""`results.md`: every measured value next to the paper's."""

from __future__ import annotations

from lerobot_latent.evaluation.paper import PAPER
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS

#: Column order and headers of the table.
METRICS = {
    "recon_rel_pca": "accuracy: test MSE / PCA",
    "control_rel_pca": "controllability: error / PCA",
    "r2": "consistency R²",
    "latent_angle_deg": "z₁/z₂ angle (°)",
    "reach_final_dist": "reach final distance",
    "reach_path_length": "reach path length",
    "reach_full_final_dist": "variant, z = ±1 held: final distance",
    "reach_full_path_length": "variant, z = ±1 held: path length",
    "zero_input_ratio": "‖φ(0, s)‖ / median ‖a‖",
    "zero_input_moving_ratio": "‖φ(0, s)‖ / median moving ‖a‖",
    "zero_tool_speed_ratio": "tool speed at 0 / moving",
    "reachable_fraction": "demos within ±1",
    "monotone_fraction": "monotone states",
    "max_step_ratio": "max step / mean step",
    "zero_slope_ratio": "slope at 0 / overall",
}


def _format(mean: float, std: float | None) -> str:
    return f"{mean:.3g}" if std is None else f"{mean:.3g} ± {std:.2g}"


def results_table(results: dict, task: str) -> str:
    """A Markdown table of one task: a row per model, `measured (paper)` per metric."""
    models = [m for m in MODELS if m in results[task]]
    names = [name for name in METRICS if any(name in results[task][m] for m in models)]
    lines = [
        "| model | " + " | ".join(METRICS[name] for name in names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for model in models:
        cells = []
        for name in names:
            value = results[task][model].get(name)
            cell = "–" if value is None else _format(value["mean"], value["std"])
            paper = PAPER.get(task, {}).get(model, {}).get(name)
            if paper is not None:
                cell += f" ({_format(*paper)})"
            cells.append(cell)
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def results_markdown(results: dict, header: str) -> str:
    """The whole `results.md`: one table per task, paper values in parentheses."""
    sections = [header]
    for task in results:
        n = next(iter(next(iter(results[task].values())).values()))["n"]
        sections.append(f"## {task}\n\nMean ± SD over {n} seeds; the paper's value in parentheses.")
        sections.append(results_table(results, task))
    return "\n\n".join(sections) + "\n"
