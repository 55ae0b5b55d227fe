"""Summaries, success rates with their 95% (Wilson score) intervals, and the paper's hypothesis tests
over per-trial measures."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats

from lerobot_latent.evaluation.metrics import summarize


def summarize_conditions(trials: dict[str, dict[str, list[float]]]) -> dict[str, dict[str, dict]]:
    """`condition → measure → {"mean", "std", "n"}` of per-trial values (population SD)."""
    return {
        condition: {measure: summarize(values) for measure, values in measures.items()}
        for condition, measures in trials.items()
    }


def t_test(
    trials: dict[str, dict[str, list[float]]], measure: str, a: str, b: str, paired: bool = False
) -> dict[str, float | str]:
    """Student's t-test of `measure` between conditions `a` and `b` (independent, as the eating study's
    t(158), or paired over participants). A positive t means `a`'s mean is larger."""
    x, y = np.asarray(trials[a][measure], float), np.asarray(trials[b][measure], float)
    if paired:
        if len(x) != len(y):
            raise ValueError(f"A paired test needs equally many values, got {len(x)} and {len(y)}.")
        result, df = stats.ttest_rel(x, y), len(x) - 1
    else:
        result, df = stats.ttest_ind(x, y), len(x) + len(y) - 2
    t, p = float(result.statistic), float(result.pvalue)
    return {"measure": measure, "a": a, "b": b, "t": t if np.isfinite(t) else 0.0, "df": df, "p": p}


def success_interval(outcomes: Sequence[bool], confidence: float = 0.95) -> dict:
    """`{"k", "n", "rate", "ci"}`: successes, trials, their share and its Wilson score interval
    `[low, high]` at `confidence` (rate and interval `None` without trials)."""
    k, n = int(sum(bool(o) for o in outcomes)), len(outcomes)
    if n == 0:
        return {"k": 0, "n": 0, "rate": None, "ci": None}
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return {"k": k, "n": n, "rate": k / n, "ci": [float(ci.low), float(ci.high)]}


def success_intervals(trials: dict[str, Sequence]) -> dict[str, dict[str, dict]]:
    """Per condition, the two success rates of its trials with 95% Wilson intervals: `done` (the study's
    success: done pressed with the task's check holding) and `reached` (the task's check held at some
    step, done pressed or not)."""
    return {
        name: {
            "done": success_interval([t.success for t in condition]),
            "reached": success_interval([t.reached for t in condition]),
        }
        for name, condition in trials.items()
    }


def rate_cell(rate: dict) -> str:
    """One success rate as `k/n = rate [low, high]` (`–` without trials)."""
    if rate["n"] == 0:
        return "–"
    low, high = rate["ci"]
    return f"{rate['k']}/{rate['n']} = {rate['rate']:.2f} [{low:.2f}, {high:.2f}]"


def intervals_markdown(intervals: dict[str, dict[str, dict]], label: str = "condition") -> list[str]:
    """The success rates as a markdown table (k/n, rate, 95% Wilson interval), one row per condition."""
    lines = [
        "",
        "Success rates with 95% Wilson score intervals: *done* is the study's success (done pressed with "
        "the task's check holding); *reached* counts a trial whose task check held at any step.",
        "",
        f"| {label} | done pressed (k/n = rate [95% CI]) | reached the task's region |",
        "|---|---|---|",
    ]
    for name, rates in intervals.items():
        lines.append(f"| {name} | {rate_cell(rates['done'])} | {rate_cell(rates['reached'])} |")
    return lines
