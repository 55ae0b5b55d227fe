"""How far the cooking study's trials got: the sub-goals of each sub-task that a trial reached.

A trial that times out counts as a failure, which says nothing about whether the participant never
grasped the container or poured everything and only missed the bin. Cook's `info` reports every check
each step; the trial keeps each check's largest value (`Trial.metrics_max`), and a sub-goal is
*reached* when its check was true at some step of the trial (`returned`: the flour, once held, stands
let go on the shelf at the trial's end, since it stands there from the start). `done` is the sub-task's
success check passing at some step, whether or not the participant then pressed done.
"""

from __future__ import annotations

from collections.abc import Callable

from lerobot_latent.studies.rollouts import Trial

Milestone = Callable[[Trial], bool]


def ever(key: str) -> Milestone:
    """The `info` check `key` was true at some step of the trial."""
    return lambda trial: trial.metrics_max.get(key, 0.0) >= 0.5


def returned(trial: Trial) -> bool:
    """The flour was held, then let go standing on the shelf (at the trial's end)."""
    return ever("flour_held")(trial) and trial.metrics.get("flour_on_shelf", 0.0) >= 0.5


#: Each sub-task's sub-goals in the order a person reaches them (their Cook `info` checks).
MILESTONES: dict[str, tuple[tuple[str, Milestone], ...]] = {
    "eggs": (
        ("grasped", ever("eggs_held")),
        ("poured", ever("eggs_poured")),
        ("in bin", ever("eggs_in_bin")),
        ("done", ever("eggs_success")),
    ),
    "flour": (
        ("grasped", ever("flour_held")),
        ("metered", ever("flour_metered")),
        ("returned", returned),
        ("done", ever("flour_success")),
    ),
    "apple": (
        ("grasped", ever("apple_held")),
        ("in bowl", ever("apple_in_bowl")),
        ("stirred", ever("apple_stirred")),
        ("done", ever("apple_success")),
    ),
}


def phase_progress(trials: list[Trial], phase: str) -> dict[str, int]:
    """Trials of one phase (a sub-task, or `recipe` for all three) that reached each sub-goal."""
    subtasks = list(MILESTONES) if phase == "recipe" else [phase]
    return {
        f"{subtask} {label}": sum(bool(reached(trial)) for trial in trials)
        for subtask in subtasks
        for label, reached in MILESTONES[subtask]
    }


def cooking_progress(trials: dict[str, dict[str, list[Trial]]]) -> dict[str, dict[str, dict]]:
    """Per condition and phase: the number of trials and how many reached each sub-goal."""
    return {
        name: {
            phase: {"trials": len(phase_trials), "reached": phase_progress(phase_trials, phase)}
            for phase, phase_trials in phases.items()
        }
        for name, phases in trials.items()
    }


def progress_markdown(progress: dict[str, dict[str, dict]]) -> list[str]:
    """A table, one row per phase and sub-goal, one column per condition (reached / trials)."""
    conditions = list(progress)
    lines = [
        "",
        "How far the trials got: trials that reached each sub-goal (its check true at some step), per "
        "phase (`recipe`: the whole recipe's trials).",
        "",
        "| phase | sub-goal | " + " | ".join(conditions) + " |",
        "|---|---|" + "---|" * len(conditions),
    ]
    for phase, first in progress[conditions[0]].items():
        for goal in first["reached"]:
            cells = [
                f"{progress[c][phase]['reached'][goal]}/{progress[c][phase]['trials']}" for c in conditions
            ]
            lines.append(f"| {phase} | {goal} | " + " | ".join(cells) + " |")
    return lines
