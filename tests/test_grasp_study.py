"""The grasp-style study's pieces: the evenly spaced intended styles, the operator's Grasp view through a
demonstrated grasp, the settings, and the outputs' schema (from synthetic trials: the rollouts
themselves are exercised by `lerobot-latent-study --study=grasp --quick=true`)."""

import json

import numpy as np
import pytest

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.studies import grasp, study
from lerobot_latent.studies.grasp import CONDITIONS, MEASURES, TESTED, GraspSettings
from lerobot_latent.studies.rollouts import Trial
from lerobot_latent.studies.study import StudyConfig, run_study


def test_intended_styles_are_evenly_spaced_and_the_view_follows_a_demonstrated_grasp():
    """A demonstration drives the arm while the operator watches: the view's sub-goals and gripper wishes
    follow it, the operator presses the gripper button, and the episode record keeps the task's
    achieved style."""
    from lerobot_latent.foundations.operator_input import GRIPPER
    from lerobot_latent.operators.configuration_rational import RationalOperatorConfig
    from lerobot_latent.operators.env import OperatorEnv
    from lerobot_latent.tasks.robosuite import RobosuiteGraspConfig
    from lerobot_latent.tasks.robosuite.views import GraspView
    from robosuite_tasks.grasp_demonstrator import GraspDemonstrator

    raw = RobosuiteGraspConfig(task_variant="drill", style_levels=4, episode_length=160).make_env()
    env = OperatorEnv(raw, RationalOperatorConfig(), view=GraspView, axes=2, num_modes=2, participant=1)
    try:
        styles = [float(env.reset(seed=seed)[1]["goal"][0]) for seed in (8, 5, 2, 7)]
        np.testing.assert_allclose(styles, [-1.0, -1 / 3, 1 / 3, 1.0], atol=1e-6)
        observation, info = env.reset(seed=1)
        assert isinstance(env.view, GraspView)
        demonstrator = GraspDemonstrator(lift_range=(0.13, 0.13))
        demonstrator.reset(raw, observation, info, np.random.default_rng(1))
        phases, presses = [env.view.phase], [info["operator_buttons"][GRIPPER]]
        for _ in range(159):
            observation, _, terminated, _, info = env.step(demonstrator.act(observation))
            phases.append(env.view.phase)
            presses.append(info["operator_buttons"][GRIPPER])
            assert info["operator_target"].shape == (5,)
            if terminated:  # the operator saw the lift held and pressed done
                break
        assert list(dict.fromkeys(phases)) == ["reach", "approach", "close", "lift"]
        assert presses[0] == -1.0  # the first wish (open) is pressed for
        close = phases.index("close")
        assert 1.0 in presses[close:] and -1.0 not in presses[1:]
        assert terminated and info["is_success"]
        assert phases.count("lift") > env.view.hold_steps
        record = env.episodes[-1]
        assert record.done_pressed and record.metrics["style_error"] <= 0.2
        assert record.metrics["achieved_style"] == pytest.approx(-1 / 3, abs=0.2)
    finally:
        env.close()


def test_settings_quick_and_bad_flags():
    cfg = StudyConfig(study="grasp", quick=True)
    assert cfg.grasp.objects == ["drill"] and cfg.grasp.styles == 4
    assert cfg.grasp.participants * cfg.grasp.trials % cfg.grasp.styles == 0
    kept = StudyConfig(study="grasp", quick=True, grasp=GraspSettings(participants=3))
    assert kept.grasp.participants == 3
    with pytest.raises(ValueError, match="--grasp.objects"):
        GraspSettings(objects=["mug"])
    with pytest.raises(ValueError, match="--grasp.styles"):
        GraspSettings(styles=0)
    with pytest.raises(ValueError, match="--grasp.time_limit_s"):
        GraspSettings(time_limit_s=float("nan"))


def synthetic_trials() -> dict[str, list[Trial]]:
    """Two objects; the end effector reaches every intended style, the cVAE always the same one."""
    rng = np.random.default_rng(0)
    trials = {}
    for variant in ("bottle", "drill"):
        for condition in CONDITIONS:
            trials[f"{variant}/{condition}"] = []
            for k, style in enumerate(np.linspace(-1, 1, 6)):
                achieved = style + 0.05 * rng.standard_normal() if condition == "end_effector" else 0.3
                trials[f"{variant}/{condition}"].append(
                    Trial(
                        participant=k % 2,
                        success=condition == "end_effector" and k % 3 > 0,
                        completion_time_s=float(rng.uniform(4, 15)),
                        joystick_input=1.0,
                        trajectory_length_m=0.4,
                        path=rng.normal(size=(5, 3)),
                        robot_states=np.zeros((5, 8)),
                        metrics={"achieved_style": achieved, "style_error": abs(achieved - style)},
                        goal=(float(style),),
                    )
                )
    return trials


def test_outputs_schema_from_synthetic_trials(tmp_path, monkeypatch):
    trials = synthetic_trials()
    held = [{"stick": 0.5, "achieved_style": 0.4, "grasped": True, "max_lift_m": 0.2, "lifted": True}]
    trained = {
        "bottle": {"dataset_root": "x", "held_stick": held},
        "drill": {"dataset_root": "y", "held_stick": []},
    }
    monkeypatch.setattr(grasp, "grasp_conditions", lambda *args: (trials, {name: 1.0 for name in trials}))
    monkeypatch.setattr(study, "prepare_grasp", lambda *args: ({}, trained))
    demonstrated = np.random.default_rng(1).normal(size=(100, 8))
    coverage = StateCoverage(demonstrated, np.repeat(np.arange(10), 10))
    monkeypatch.setattr(grasp, "state_coverages", lambda trained: {v: coverage for v in trained})
    cfg = StudyConfig(study="grasp", output_dir=str(tmp_path / "grasp"))
    run_study(cfg)
    out = tmp_path / "grasp"
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {
        *trials,
        "rates",
        "tests",
        "coverage",
        "out_of_distribution",
        "out_of_distribution_threshold",
        "held_stick",
    }
    assert results["held_stick"] == {"bottle": held, "drill": []}
    assert set(results["out_of_distribution"]) == set(trials)
    assert all(counts["trials"] == 6 for counts in results["out_of_distribution"].values())
    for name in trials:
        assert set(results[name]) == set(MEASURES)
        assert all(value["n"] == 6 and value["std"] >= 0 for value in results[name].values())
    assert results["drill/end_effector"]["success_rate"]["mean"] == pytest.approx(4 / 6)
    assert results["rates"]["drill/end_effector"]["done"]["k"] == 4
    assert results["rates"]["drill/cvae"]["reached"]["k"] == 0
    assert results["drill/cvae"]["style_reached"]["mean"] == pytest.approx(1 / 6)  # only style 0.2
    assert [(t["a"], t["b"], t["measure"]) for t in results["tests"]] == [
        (f"{v}/end_effector", f"{v}/cvae", m) for v in ("bottle", "drill") for m in TESTED
    ]
    assert all(set(t) == {"measure", "a", "b", "t", "df", "p"} and t["df"] == 10 for t in results["tests"])
    assert results["coverage"]["drill/end_effector"]["pearson"]["r"] > 0.95
    assert results["coverage"]["drill/cvae"]["pearson"] is None  # the achieved style never varies
    assert len(results["coverage"]["bottle/cvae"]["achieved_mean"]) == 6
    table = (out / "results.md").read_text()
    assert (
        "trials that left" in table
        and "| drill/cvae |" in table
        and "drill/end_effector − drill/cvae: style_error" in table
        and "| bottle | +0.50 | +0.40 | yes | 0.200 | yes |" in table
        and "the style latent (`--grasp.latent=style`" in table
    )
    for figure in ("measures.png", "styles.png"):
        assert (out / figure).stat().st_size > 10_000
    per_trial = json.loads((out / "trials.json").read_text())
    assert per_trial["bottle/cvae"][0]["goal"] == [-1.0] and "robot_states" not in per_trial["bottle/cvae"][0]
    assert json.loads((out / "run.json").read_text())["trained"]["drill"]["dataset_root"] == "y"


def test_the_default_cvae_is_the_style_latent_and_the_flag_switches_to_the_velocity_latent(monkeypatch):
    """`--grasp.latent`: the paper's decoder by default (no zero-input construction, no proportionality,
    no deadband); `velocity` gives the policy's joystick-ready defaults; both reach the trainer."""
    import draccus

    from lerobot_latent.policies.latent_action import LatentActionConfig

    style = grasp.cvae_config(GraspSettings())
    assert GraspSettings().latent == "style"
    assert (style.exact_zero_input, style.proportional_weight, style.deadband) == (False, 0.0, 0.0)
    cfg = draccus.parse(StudyConfig, args=["--study=grasp", "--grasp.latent=velocity"])
    velocity = grasp.cvae_config(cfg.grasp)
    defaults = LatentActionConfig()
    assert (velocity.exact_zero_input, velocity.proportional_weight, velocity.deadband) == (
        defaults.exact_zero_input,
        defaults.proportional_weight,
        defaults.deadband,
    )
    with pytest.raises(ValueError, match="--grasp.latent"):
        GraspSettings(latent="position")
    with pytest.raises(ValueError, match="--grasp.held_stick"):
        GraspSettings(held_stick=[2.0])
    trained = []

    def train(config, dataset, steps, seed):
        trained.append(config)
        raise RuntimeError("stop after the config")

    monkeypatch.setattr(grasp, "record_demonstrations", lambda *args: None)
    monkeypatch.setattr(grasp, "train_latent_policy", train)
    for settings in (GraspSettings(), cfg.grasp):
        with pytest.raises(RuntimeError, match="stop"):
            grasp.train_cvae(None, "drill", settings, 0)
    assert [c.exact_zero_input for c in trained] == [False, True]
    assert [(c.model, c.latent_dim) for c in trained] == [("cvae", 1)] * 2


def test_held_stick_holds_each_value_for_the_whole_trial(monkeypatch):
    """The held-stick check feeds one constant stick value per trial to the decoder, from the task's
    start, and reports what the task's info says."""
    from lerobot_latent.tasks.robosuite import RobosuiteGraspConfig

    seen = []

    class Controller:
        def step(self, z, q):
            seen.append((float(z[0]), q.shape))
            action = np.zeros(8)
            action[1] = 0.5 * z[0]  # the shoulder moves with the stick
            return action

    monkeypatch.setattr(grasp.LatentController, "from_pretrained", lambda path: Controller())
    settings = GraspSettings(held_stick=[-1.0, 0.0, 1.0], time_limit_s=0.5)
    rows = grasp.held_stick("ckpt", "drill", settings, seed=3)
    steps = round(0.5 * RobosuiteGraspConfig().fps)
    assert [z for z, _ in seen] == [-1.0] * steps + [0.0] * steps + [1.0] * steps
    assert all(shape == (8,) for _, shape in seen)
    assert [row["stick"] for row in rows] == [-1.0, 0.0, 1.0]
    assert all(set(row) == {"stick", "achieved_style", "grasped", "max_lift_m", "lifted"} for row in rows)
    assert not any(row["grasped"] or row["lifted"] for row in rows)  # 0.5 s grasps nothing
    assert rows[0]["achieved_style"] != rows[2]["achieved_style"]
