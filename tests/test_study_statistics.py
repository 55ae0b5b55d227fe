"""The studies' summaries and t-tests on values with known answers."""

import numpy as np
import pytest

from lerobot_latent.studies.statistics import summarize_conditions, t_test


def test_independent_t_test_matches_the_textbook_formula():
    a, b = [1.0, 2.0, 3.0, 4.0], [3.0, 4.0, 5.0, 6.0, 7.0]
    trials = {"x": {"time": a}, "y": {"time": b}}
    result = t_test(trials, "time", "x", "y")
    pooled = ((len(a) - 1) * np.var(a, ddof=1) + (len(b) - 1) * np.var(b, ddof=1)) / (len(a) + len(b) - 2)
    expected = (np.mean(a) - np.mean(b)) / np.sqrt(pooled * (1 / len(a) + 1 / len(b)))
    assert result["t"] == pytest.approx(expected)
    assert result["df"] == 7 and 0 < result["p"] < 0.05
    assert (result["measure"], result["a"], result["b"]) == ("time", "x", "y")


def test_paired_t_test_and_its_input_check():
    trials = {"x": {"input": [1.0, 2.0, 3.5]}, "y": {"input": [2.0, 3.1, 4.4]}}
    result = t_test(trials, "input", "x", "y", paired=True)
    assert result["df"] == 2 and result["t"] < 0
    with pytest.raises(ValueError, match="equally many"):
        t_test({"x": {"m": [1.0, 2.0]}, "y": {"m": [1.0]}}, "m", "x", "y", paired=True)


def test_summaries_per_condition_and_measure():
    summary = summarize_conditions({"cvae": {"time": [1.0, 3.0]}})
    assert summary == {"cvae": {"time": {"mean": 2.0, "std": 1.0, "n": 2}}}


def test_wilson_interval_matches_the_formula_and_handles_the_edges():
    from lerobot_latent.studies.statistics import success_interval

    def wilson(k, n, z=1.959963984540054):
        p = k / n
        centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)

    for k, n in ((44, 50), (6, 50), (0, 8), (8, 8)):
        rate = success_interval([True] * k + [False] * (n - k))
        assert (rate["k"], rate["n"], rate["rate"]) == (k, n, k / n)
        assert rate["ci"] == pytest.approx(wilson(k, n))
        assert 0 <= rate["ci"][0] <= k / n <= rate["ci"][1] <= 1
    assert success_interval([]) == {"k": 0, "n": 0, "rate": None, "ci": None}


def test_reached_counts_a_trial_whose_check_held_at_any_step():
    from lerobot_latent.operators.env import EpisodeRecord
    from lerobot_latent.studies.rollouts import Trial, measure
    from lerobot_latent.studies.statistics import intervals_markdown, success_intervals

    def record(success, done):
        steps = len(success)
        return EpisodeRecord(
            0, 1, np.zeros(3), latent=[np.zeros(2)] * steps, end_effector=[np.zeros(3)] * steps,
            success=success, done_pressed=done,
        )  # fmt: skip

    passed_through = measure(record([False, True, True, False], done=False), 0.05)  # timed out after it
    pressed_there = measure(record([False, True], done=True), 0.05)
    pressed_away = measure(record([False, True, False], done=True), 0.05)  # done outside: a failure
    never = measure(record([False, False], done=False), 0.05)
    assert [t.success for t in (passed_through, pressed_there, pressed_away, never)] == [0, 1, 0, 0]
    assert [t.reached for t in (passed_through, pressed_there, pressed_away, never)] == [1, 1, 1, 0]
    assert Trial(0, True, 1.0, 1.0, 0.1, np.zeros((2, 3)), np.zeros((2, 8))).reached  # success reached
    rates = success_intervals({"cvae": [passed_through, pressed_there, pressed_away, never]})["cvae"]
    assert (rates["done"]["k"], rates["reached"]["k"], rates["reached"]["n"]) == (1, 3, 4)
    table = "\n".join(intervals_markdown({"cvae": rates}))
    assert "| cvae | 1/4 = 0.25 [" in table and "| 3/4 = 0.75 [" in table
