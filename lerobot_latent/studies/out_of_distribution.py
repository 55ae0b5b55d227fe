"""The paper's §VII limitation in a study: how often each condition's trials left the demonstrated
states, and how often those trials then failed (`lerobot_latent.coverage` measures the distance)."""

from __future__ import annotations

import numpy as np

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.evaluation.metrics import summarize
from lerobot_latent.studies.rollouts import Trial


def out_of_distribution(trials: dict[str, list[Trial]], coverage: StateCoverage) -> dict[str, dict]:
    """Per condition: trials that left the training states (`left`), and of those the ones that failed
    (`failed_after_leaving`), the failures that never left (`failed_inside`), and the largest novelty per
    trial (`max_novelty`: `{mean, std, n}`). Every condition is measured against the same training states
    (the learned interface's demonstrations), whether or not its interface was trained on them."""
    summary = {}
    for name, condition in trials.items():
        excursions = [coverage.excursion(trial.robot_states) for trial in condition]
        left = np.array([e.left for e in excursions])
        failed = np.array([not trial.success for trial in condition])
        novelty = [e.max_novelty for e in excursions if np.isfinite(e.max_novelty)]
        summary[name] = {
            "trials": len(condition),
            "left": int(left.sum()),
            "failed_after_leaving": int((left & failed).sum()),
            "failed_inside": int((~left & failed).sum()),
            "max_novelty": summarize(novelty) if novelty else {"mean": None, "std": None, "n": 0},
        }
    return summary


def out_of_distribution_markdown(summary: dict[str, dict], threshold: float) -> list[str]:
    """`results.md` lines: the out-of-distribution counts per condition."""
    lines = [
        "",
        f"Out of the demonstrated states (novelty > {threshold:.2f}: beyond 99% of held-out demonstration "
        "frames; `lerobot_latent.coverage`):",
        "",
        "| condition | trials that left | of those failed | failed without leaving | max novelty |",
        "|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        novelty = s["max_novelty"]
        shown = "—" if novelty["n"] == 0 else f"{novelty['mean']:.3g} ± {novelty['std']:.2g}"
        lines.append(
            f"| {name} | {s['left']}/{s['trials']} | {s['failed_after_leaving']}/{s['left']} | "
            f"{s['failed_inside']}/{s['trials'] - s['left']} | {shown} |"
        )
    return lines
