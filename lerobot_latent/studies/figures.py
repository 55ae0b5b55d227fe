"""The studies' figures: measures per condition (paper Fig. 10) and example end-effector paths (Fig. 9)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_latent.studies.rollouts import Trial  # noqa: E402

#: Measure → axis label.
MEASURES = {
    "success_rate": "success rate (done)",
    "reached_rate": "reached the task's region",
    "completion_time_s": "completion time (s)",
    "joystick_input": "joystick input (s)",
    "trajectory_length_m": "trajectory length (m)",
}


def measure_values(trials: list[Trial], measure: str) -> np.ndarray:
    """Per-trial values of a measure (success and reached as 0/1)."""
    name = {"success_rate": "success", "reached_rate": "reached"}.get(measure, measure)
    return np.array([float(getattr(trial, name)) for trial in trials])


def bars_figure(trials: dict[str, list[Trial]], path: Path) -> Path:
    """One panel per measure: the mean per condition, whiskers at the 10th and 90th percentiles."""
    figure, axes = plt.subplots(1, len(MEASURES), figsize=(4 * len(MEASURES), 3.2))
    names = list(trials)
    for ax, (measure, label) in zip(axes, MEASURES.items(), strict=True):
        values = [measure_values(trials[name], measure) for name in names]
        colors = ["tab:orange" if name == "cvae" else "tab:gray" for name in names]
        ax.bar(range(len(names)), [v.mean() for v in values], color=colors)
        # Whiskers from the 10th to the 90th percentile (a skewed measure's mean may lie outside them).
        low, high = zip(*(np.percentile(v, [10, 90]) for v in values), strict=True)
        ax.vlines(range(len(names)), low, high, color="black", lw=1.2)
        ax.hlines(
            [*low, *high], *np.transpose([(i - 0.1, i + 0.1) for i in range(len(names))] * 2), color="black"
        )
        ax.set_xticks(range(len(names)), [name.replace("_", "\n") for name in names], fontsize=8)
        ax.set_title(label, fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def trajectories_figure(trials: dict[str, list[Trial]], conditions: tuple[str, ...], path: Path) -> Path:
    """End-effector paths seen from above (x, y) for each condition; the start is the black dot."""
    figure, axes = plt.subplots(
        1, len(conditions), figsize=(4 * len(conditions), 4), sharex=True, sharey=True
    )
    for ax, name in zip(np.atleast_1d(axes), conditions, strict=True):
        for trial in trials[name]:
            color = "tab:green" if trial.success else "tab:red"
            ax.plot(trial.path[:, 0], trial.path[:, 1], color=color, lw=0.8, alpha=0.7)
        start = trials[name][0].path[0]
        ax.plot(start[0], start[1], "ko")
        ax.set_title(f"{name} (green: success)", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal")
    np.atleast_1d(axes)[0].set_ylabel("y (m)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
