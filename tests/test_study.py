"""`lerobot-latent-study --study=eating` end to end at a tiny size: every output is written, every
condition ran through LeRobot's rollout with the same participants, and bad flags are refused."""

import json

import pytest

from lerobot_latent.studies.eating import CONDITIONS, EatingSettings
from lerobot_latent.studies.figures import MEASURES
from lerobot_latent.studies.study import StudyConfig, run_study


def test_tiny_eating_study_writes_results_tests_and_figures(tmp_path):
    settings = EatingSettings(
        participants=2, trials=1, familiarization=0, demonstrations=6, train_steps=200, workers=1
    )
    cfg = StudyConfig(study="eating", output_dir=str(tmp_path / "eating"), eating=settings)
    run_study(cfg)
    out = tmp_path / "eating"
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {*CONDITIONS, "tests", "out_of_distribution", "out_of_distribution_threshold"}
    for condition in CONDITIONS:
        counts = results["out_of_distribution"][condition]
        assert counts["trials"] == 2 and 0 <= counts["failed_after_leaving"] <= counts["left"] <= 2
    for condition in CONDITIONS:
        assert set(results[condition]) == set(MEASURES)
        for value in results[condition].values():
            assert value["n"] == 2 and value["std"] >= 0
        assert 0 <= results[condition]["success_rate"]["mean"] <= 1
        assert results[condition]["completion_time_s"]["mean"] > 0
    assert [test["measure"] for test in results["tests"]] == [
        "completion_time_s",
        "joystick_input",
        "trajectory_length_m",
    ]
    assert all(
        test["df"] == 2 and test["a"] == "high_assist" and test["b"] == "cvae" for test in results["tests"]
    )
    table = (out / "results.md").read_text()
    assert "paper: 44/50" in table and "t(158) = 9.39" in table and "trials that left" in table
    for figure in ("measures.png", "trajectories.png"):
        assert (out / figure).stat().st_size > 10_000
    run = json.loads((out / "run.json").read_text())
    assert run["trained"]["alignment"]["error_after_deg"] <= run["trained"]["alignment"]["error_before_deg"]


def test_bad_study_flags_are_refused(tmp_path):
    with pytest.raises(ValueError, match="--study must be one of"):
        StudyConfig(study="baking")
    from lerobot_latent.foundations.operator_contract import NoOperatorConfig

    with pytest.raises(ValueError, match="simulated participants"):
        StudyConfig(operator=NoOperatorConfig())
    (tmp_path / "keep").write_text("x")
    with pytest.raises(FileExistsError, match="--overwrite=true"):
        run_study(StudyConfig(output_dir=str(tmp_path)))
    assert (tmp_path / "keep").read_text() == "x"


def test_bars_figure_whiskers_when_the_mean_lies_outside_the_percentiles(tmp_path):
    """A skewed measure (most trials fast, one timeout) has its mean above the 90th percentile."""
    import numpy as np

    from lerobot_latent.studies.figures import bars_figure
    from lerobot_latent.studies.rollouts import Trial

    def trial(time_s: float) -> Trial:
        return Trial(0, True, time_s, 1.0, 0.1, np.zeros((2, 3)), np.zeros((2, 8)))

    trials = {"cvae": [trial(1.0)] * 19 + [trial(100.0)], "high_assist": [trial(2.0)] * 20}
    assert bars_figure(trials, tmp_path / "bars.png").stat().st_size > 5_000
