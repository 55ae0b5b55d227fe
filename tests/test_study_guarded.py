"""`--eating.extra_conditions=[cvae_guarded]`: the eating study's `cvae_guarded` condition at a tiny
size (the same data and recipe as `cvae`, trained with the guard, the same participants; its trials
report the guard)."""

import json

from lerobot_latent.studies.eating import CONDITIONS, GUARDED, EatingSettings
from lerobot_latent.studies.study import StudyConfig, run_study


def test_guarded_is_opt_in_and_only_adds_the_guard():
    assert EatingSettings().conditions == CONDITIONS
    guarded = EatingSettings(extra_conditions=[GUARDED])
    assert guarded.conditions == (*CONDITIONS, GUARDED)
    plain, with_guard = guarded.cvae_config(), guarded.cvae_config("end_effector")
    assert plain.guard == "off" and with_guard.guard == "end_effector"
    assert {k: v for k, v in vars(plain).items() if k != "guard"} == {
        k: v for k, v in vars(with_guard).items() if k != "guard"
    }


def test_tiny_eating_study_with_the_guarded_cvae(tmp_path):
    settings = EatingSettings(
        participants=2,
        trials=1,
        familiarization=0,
        demonstrations=4,
        train_steps=100,
        time_limit_s=3.0,
        workers=1,
        extra_conditions=[GUARDED],
    )
    out = tmp_path / "eating"
    run_study(StudyConfig(study="eating", output_dir=str(out), eating=settings))
    results = json.loads((out / "results.json").read_text())
    assert results["rates"][GUARDED]["done"]["n"] == 2
    guard = results["guard"][GUARDED]
    assert 0.0 <= guard["fallback_share_mean"] <= 1.0 and guard["trials"] == 2
    trials = json.loads((out / "trials.json").read_text())[GUARDED]
    assert all(0.0 <= t["fallback_share"] <= 1.0 and t["hand_overs"] >= 0 for t in trials)
    assert f"| {GUARDED} |" in (out / "results.md").read_text()
    run = json.loads((out / "run.json").read_text())
    assert run["trained"][GUARDED]["dataset_root"] == run["trained"]["dataset_root"]
    print((out / "results.md").read_text())
