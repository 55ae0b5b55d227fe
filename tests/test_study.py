"""`lerobot-latent-study --study=eating` end to end at a tiny size: every output is written, every
condition ran through LeRobot's rollout with the same participants, and bad flags are refused."""

import dataclasses
import json

import draccus
import pytest

from lerobot_latent.operators import ExpertOperatorConfig
from lerobot_latent.studies.eating import CONDITIONS, EatingSettings
from lerobot_latent.studies.figures import MEASURES
from lerobot_latent.studies.study import StudyConfig, run_study


def test_tiny_eating_study_writes_results_tests_and_figures(tiny_eating_study):
    """The CLI run shared with test_study_resume.py (`tests.conftest.TINY_EATING`)."""
    out = tiny_eating_study
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {
        *CONDITIONS,
        "rates",
        "tests",
        "out_of_distribution",
        "out_of_distribution_threshold",
    }
    for condition in CONDITIONS:
        done, reached = results["rates"][condition]["done"], results["rates"][condition]["reached"]
        assert done["n"] == reached["n"] == 2 and done["k"] <= reached["k"]
        assert done["rate"] == results[condition]["success_rate"]["mean"]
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
    assert "reached the task's region" in table and "95% Wilson" in table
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


def test_default_eating_study_has_50_trials_per_condition():
    settings = StudyConfig().eating
    assert settings.participants * settings.trials == 50


def test_beta_sweep_trains_once_and_runs_the_same_participants_at_each_beta(tmp_path, monkeypatch):
    import numpy as np

    from lerobot_latent.coverage import StateCoverage
    from lerobot_latent.studies import study
    from lerobot_latent.studies.rollouts import Trial

    prepared, seen = [], []

    def prepare(output_dir, settings, operator, seed):
        prepared.append(operator)
        return {name: (tmp_path, 1) for name in CONDITIONS}, {"dataset_root": "x"}

    def conditions(checkpoints, settings, operator, seed, output_dir=None):
        seen.append(operator)
        rng = np.random.default_rng(0)
        beta = operator.participant(0).beta  # participant 0 at this β
        return {
            name: [
                Trial(
                    i, i < (3 if beta > 5 else 1), 2.0 + i, 1.0, 0.1, rng.random((3, 3)), rng.random((3, 8))
                )
                for i in range(4)
            ]
            for name in CONDITIONS
        }

    training = np.random.default_rng(1).random((50, 8))
    monkeypatch.setattr(study, "prepare_eating", prepare)
    monkeypatch.setattr(study, "eating_conditions", conditions)
    monkeypatch.setattr(
        study, "demonstration_coverage", lambda root: StateCoverage(training, np.arange(50) // 10)
    )
    monkeypatch.setattr(study, "bars_figure", lambda *args: None)
    monkeypatch.setattr(study, "trajectories_figure", lambda *args: None)
    cfg = draccus.parse(StudyConfig, args=[f"--output_dir={tmp_path / 'sweep'}", "--betas=[3,30,inf]"])
    results = run_study(cfg)
    assert len(prepared) == 1 and [op.fixed_beta for op in seen] == [3.0, 30.0, float("inf")]
    drawn = cfg.operator.sample(2)
    for op in seen:  # the same participant at each β: only β differs from the population's draw
        assert dataclasses.replace(op.participant(2), beta=drawn.beta) == drawn
    assert set(results) == {"3", "30", "inf"}
    out = tmp_path / "sweep"
    for folder in ("beta_3", "beta_30", "beta_inf"):
        assert "β = " in (out / folder / "results.md").read_text()
    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["3"]["cvae"]["done"]["k"] == 1 and sweep["inf"]["cvae"]["done"]["k"] == 3
    assert "| inf | cvae | 3/4 = 0.75 [" in (out / "sweep.md").read_text()


def test_noise_free_expert_and_sweep_flags_parse_and_refuse():
    cfg = draccus.parse(StudyConfig, args=["--operator.type=expert", "--operator.noise_free=true"])
    assert cfg.operator.noise_free and cfg.operator.participant(0).noise == 0.0
    assert draccus.parse(StudyConfig, args=["--operator.fixed_beta=inf"]).operator.fixed_beta == float("inf")
    with pytest.raises(ValueError, match="drop --operator.noise_free"):
        StudyConfig(operator=ExpertOperatorConfig(noise_free=True), betas=[3.0])
    with pytest.raises(ValueError, match="distinct"):
        StudyConfig(betas=[3.0, 3.0])


def test_the_eating_cvae_trains_with_relabeling_by_default_and_refuses_bad_settings():
    config = EatingSettings().cvae_config()
    assert (config.relabel_copies, config.relabel_sigma, config.relabel_horizon) == (5, 0.05, 5)
    assert config.relabel_task == "robosuite_feed"
    assert EatingSettings(relabel_copies=0).cvae_config().relabel_copies == 0
    with pytest.raises(ValueError, match="--eating.relabel_copies"):
        StudyConfig(study="eating", eating=EatingSettings(relabel_copies=-1))


def test_the_eating_demonstrations_have_coverage_by_default_and_refuse_bad_noise():
    settings = EatingSettings()
    assert settings.demonstrations_env().start_noise == 0.05 and settings.dart_noise == 0.03
    assert EatingSettings(start_noise=0.0).demonstrations_env().start_noise == 0.0
    with pytest.raises(ValueError, match="--eating.start_noise"):
        StudyConfig(study="eating", eating=EatingSettings(start_noise=-0.1))
    with pytest.raises(ValueError, match="--eating.dart_noise"):
        StudyConfig(study="eating", eating=EatingSettings(dart_noise=float("nan")))
