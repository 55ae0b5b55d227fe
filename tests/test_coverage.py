"""The out-of-distribution measure (`lerobot_latent.coverage`) and its study summary."""

import numpy as np
import pytest

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.studies.out_of_distribution import out_of_distribution
from lerobot_latent.studies.rollouts import Trial


def demonstrations(n_episodes: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Densely sampled straight paths from near one start towards random ends (like scripted demos)."""
    states, episodes = [], []
    for e in range(n_episodes):
        start = rng.normal(0, 0.05, 3)
        end = start + rng.uniform(-1, 1, 3)
        states.append(np.linspace(start, end, 100))
        episodes.append(np.full(100, e))
    return np.concatenate(states), np.concatenate(episodes)


def test_novelty_is_scaled_by_held_out_demonstrations_not_by_neighbouring_frames():
    rng = np.random.default_rng(0)
    states, episodes = demonstrations(40, rng)
    coverage = StateCoverage(states, episodes)
    new_states, _ = demonstrations(10, np.random.default_rng(1))
    novelty = coverage.novelty(new_states)
    # A new demonstration is about as novel as a held-out one (1 by construction), so it stays inside...
    assert 0.3 < np.median(novelty) < 3
    assert np.mean(novelty <= coverage.threshold) > 0.9
    # ...while frames that were trained on are much closer than that.
    assert np.median(coverage.novelty(states)) < 0.5 * np.median(novelty)


def test_excursion_finds_where_a_trial_leaves_the_data():
    rng = np.random.default_rng(0)
    states, episodes = demonstrations(30, rng)
    coverage = StateCoverage(states, episodes)
    inside = states[episodes == 3][:50]
    far = np.linspace(inside[-1], inside[-1] + [5.0, 5.0, 5.0], 20)
    trial = np.concatenate([inside, far])
    excursion = coverage.excursion(trial)
    assert excursion.left and 50 <= excursion.first_step < 70
    assert excursion.max_novelty > 5 * coverage.threshold
    assert excursion.steps_outside == len(trial) - excursion.first_step
    stays = coverage.excursion(inside)
    assert not stays.left and stays.first_step is None and stays.steps_outside == 0


def test_non_finite_states_are_outside_and_bad_inputs_are_refused():
    rng = np.random.default_rng(0)
    states, episodes = demonstrations(5, rng)
    coverage = StateCoverage(states, episodes)
    novelty = coverage.novelty(np.array([[np.nan, 0, 0], [0, 0, 0]]))
    assert np.isinf(novelty[0]) and np.isfinite(novelty[1])
    assert coverage.excursion(np.array([[np.inf, 0, 0]])).left
    with pytest.raises(ValueError, match="dimensions"):
        coverage.novelty(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="at least 2 training episodes"):
        StateCoverage(states, np.zeros(len(states)))
    with pytest.raises(ValueError, match="one episode index per state"):
        StateCoverage(states, episodes[:-1])


def test_study_summary_counts_trials_that_left_and_then_failed():
    rng = np.random.default_rng(0)
    states, episodes = demonstrations(20, rng)
    coverage = StateCoverage(states, episodes)
    inside, outside = states[:30], states[:30] + 10.0

    def trial(success: bool, robot_states: np.ndarray) -> Trial:
        return Trial(0, success, 1.0, 1.0, 0.1, np.zeros((2, 3)), robot_states)

    trials = {
        "a": [trial(False, outside), trial(True, outside), trial(False, inside), trial(True, inside)],
        "b": [trial(True, inside)],
    }
    summary = out_of_distribution(trials, coverage)
    assert summary["a"] | {"max_novelty": None} == {
        "trials": 4,
        "left": 2,
        "failed_after_leaving": 1,
        "failed_inside": 1,
        "max_novelty": None,
    }
    assert summary["b"]["left"] == 0 and summary["b"]["max_novelty"]["n"] == 1
