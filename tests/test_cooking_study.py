"""The cooking study's pieces: Cook's operator view (sub-goals, gripper wishes), the results and their
paired tests, the flags, and the operators carried from task to task within a condition.

(`lerobot-latent-study --study=cooking --quick=true` itself records Cook demonstrations and runs minutes
of robosuite: docs/studies.md gives its measured time; here every piece runs at a small size.)
"""

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest

from lerobot_latent.coverage import StateCoverage
from lerobot_latent.studies.cooking import CONDITIONS, PHASES, QUICK, SUBTASKS, results_markdown, results_of
from lerobot_latent.studies.figures import MEASURES
from lerobot_latent.studies.rollouts import Trial
from lerobot_latent.studies.study import StudyConfig
from lerobot_latent.tasks.robosuite import RobosuiteCookConfig
from lerobot_latent.tasks.robosuite.views import COOK_PHASES, CookView


@pytest.fixture(scope="module")
def cook_env():
    import robosuite_tasks  # noqa: F401

    env = gym.make("robosuite_tasks/Cook-v0", subtask="eggs", episode_length=20, disable_env_checker=True)
    yield env
    env.close()


def test_cook_view_walks_the_eggs_sub_goals_with_gripper_wishes(cook_env, monkeypatch):
    """Reaching each sub-goal (the view's position put on its target, the task's state faked where a
    sub-goal waits for it) advances the view through the eggs plan, with the gripper wish of each."""
    _, info = cook_env.reset(seed=3)
    env = cook_env.unwrapped
    task = env.task_env
    view = RobosuiteCookConfig().make_view()
    assert isinstance(view, CookView)
    goal = view.reset(env, info, np.random.default_rng(0))
    assert np.allclose(goal, task.goal)
    first = view.observe(env, {}, info)
    assert first.position.shape == first.target.shape == (6,)
    assert first.gripper == -1.0 and not first.final
    # the first target: the grip site above the handle, seen as the pour point (grip + offset)
    assert np.linalg.norm(first.target[:3] - view.offset - task.grasp_point(0)) == pytest.approx(
        0.08, abs=1e-6
    )
    assert np.allclose(view.position(env)[:3], view.end_effector(env))

    wishes, seen = {}, []
    now = {"target": first.target}  # the view's position: always on the current target
    monkeypatch.setattr(view, "position", lambda env: now["target"])
    remaining = {"eggs": 1.0}
    monkeypatch.setattr(task, "fractions", lambda name: (remaining[name], 1.0 - remaining[name], 0.0))
    for _ in range(60):
        name, phase = view.plan[view.step_index]
        seen.append(phase) if not seen or seen[-1] != phase else None
        if phase == "close":
            task.held = 0  # the grasp assist engaged
        if phase == "pour":
            remaining["eggs"] = 0.0  # everything poured
        if phase == "release":
            task.held = -1
        if phase == "above_bin":  # from here the held container moves with the hand (5 cm below it)
            monkeypatch.setattr(task, "body_pose", lambda body: (now["target"][:3] - [0, 0, 0.05], np.eye(3)))
        current = view.observe(env, {}, info)
        wishes.setdefault(view.plan[view.step_index][1], current.gripper)
        now["target"] = current.target
        if current.final:
            seen.append(view.plan[view.step_index][1])
            break
    assert tuple(seen) == COOK_PHASES["eggs"][: len(seen)] and seen[-1] == "withdraw"
    assert current.final and current.gripper == -1.0
    assert wishes["descend"] == -1.0 and wishes["lift"] == 1.0 and wishes["into_bin"] == 1.0
    # while pouring the person wants the lip down (tilted by POUR_TILT about the pour axis)
    view.step_index = view.plan.index(("eggs", "pour"))
    task.held, remaining["eggs"] = 0, 1.0
    pour = view.observe(env, {}, info)
    assert np.linalg.norm(pour.target[3:]) == pytest.approx(0.1 * 1.6) and pour.gripper == 1.0
    # a dropped container sends the person back to grasping it
    task.held = -1
    assert view.plan[view.step_index] == ("eggs", "pour")
    dropped = view.observe(env, {}, info)
    assert view.plan[view.step_index][1] in ("above", "descend") and dropped.gripper == -1.0


def _trials(n: int, time: float, rng: np.random.Generator) -> list[Trial]:
    return [
        Trial(
            participant=i,
            success=bool(i % 2),
            completion_time_s=time + rng.normal(),
            joystick_input=time / 2 + rng.normal(),
            trajectory_length_m=1.0 + rng.random(),
            path=rng.random((5, 3)),
            robot_states=rng.random((5, 8)),
            # participant i got i sub-goals of each sub-task far (the flour returned at the end)
            metrics_max={
                **{f"{s}_held": float(i >= 1) for s in SUBTASKS},
                **{k: float(i >= 2) for k in ("eggs_poured", "flour_metered", "apple_stirred")},
                **{k: float(i >= 3) for k in ("eggs_in_bin", "apple_in_bowl")},
            },
            metrics={"flour_on_shelf": float(i >= 3)},
        )
        for i in range(n)
    ]


def test_results_have_the_eating_schema_and_paired_tests():
    rng = np.random.default_rng(0)
    trials = {
        name: {phase: _trials(4, 60.0 if name == "cvae" else 90.0, rng) for phase in PHASES}
        for name in CONDITIONS
    }
    training = rng.random((200, 8))
    coverage = StateCoverage(training, np.repeat(np.arange(10), 20))
    trials["cvae"]["recipe"][0] = dataclasses.replace(trials["cvae"]["recipe"][0], robot_states=training + 5)
    results = results_of(trials, coverage)
    json.dumps(results)
    assert set(results) == {
        *CONDITIONS,
        "tests",
        "out_of_distribution",
        "out_of_distribution_threshold",
        "progress",
        "rates",
    }
    assert results["rates"]["cvae"]["eggs"]["done"] == {
        "k": 2,
        "n": 4,
        "rate": 0.5,
        "ci": pytest.approx([0.15, 0.85], abs=0.01),
    }
    eggs = results["progress"]["cvae"]["eggs"]
    assert eggs["trials"] == 4
    assert eggs["reached"] == {"eggs grasped": 3, "eggs poured": 2, "eggs in bin": 1, "eggs done": 0}
    recipe = results["progress"]["end_effector"]["recipe"]["reached"]
    assert len(recipe) == 12 and recipe["flour returned"] == 1 and recipe["apple stirred"] == 2
    assert results["out_of_distribution"]["cvae"]["trials"] == 4 * len(PHASES)
    assert results["out_of_distribution"]["cvae"]["left"] >= 1
    for name in CONDITIONS:
        assert set(results[name]) == {*MEASURES, *(f"{s}_success_rate" for s in SUBTASKS)}
        assert all(set(v) == {"mean", "std", "n"} and v["n"] == 4 for v in results[name].values())
        assert results[name]["success_rate"]["mean"] == 0.5
    tests = {test["measure"]: test for test in results["tests"]}
    assert set(tests) == {"completion_time_s", "joystick_input", "trajectory_length_m"}
    for test in tests.values():
        assert test["a"] == "cvae" and test["b"] == "end_effector" and test["df"] == 3
    assert tests["completion_time_s"]["t"] < 0 and tests["completion_time_s"]["p"] < 0.05  # cVAE lower
    table = results_markdown(results, "# header")
    assert "t(10) = -6.9, p < .001" in table and "t(10) = -5.1" in table and "| cvae |" in table
    assert "trials that left" in table
    assert "| recipe | flour returned | 1/4 | 1/4 |" in table
    assert "| end_effector / recipe | 2/4 = 0.50 [0.15, 0.85] | 2/4 = 0.50 [0.15, 0.85] |" in table


def test_cooking_flags_quick_and_refusals():
    cfg = StudyConfig(study="cooking", quick=True)
    for name, value in QUICK.items():
        assert getattr(cfg.cooking, name) == value
    assert cfg.cooking.participants >= 2
    full = StudyConfig(study="cooking")
    assert full.cooking.participants == 11 and full.cooking.demonstrations == 7
    from lerobot_latent.studies.cooking import CookingSettings

    with pytest.raises(ValueError, match="participants"):
        StudyConfig(study="cooking", cooking=CookingSettings(participants=1))
    with pytest.raises(ValueError, match="recipe_time_s"):
        StudyConfig(study="cooking", cooking=CookingSettings(recipe_time_s=0.0))


def test_operators_carry_over_between_runs_of_a_condition(cae_checkpoint):
    """`run_condition(..., operators=...)`: the participants keep their operator (what they learned)
    from one task to the next, as the cooking study's sub-tasks and recipe do."""
    from lerobot_latent.operators.configuration_rational import RationalOperatorConfig
    from lerobot_latent.studies.rollouts import run_condition
    from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig

    env_cfg = PlanarSineEnvConfig(operator=RationalOperatorConfig(), operator_axes=1, episode_length=30)
    operators = {}
    first = run_condition(env_cfg, cae_checkpoint, 2, 0, 1, operators=operators)
    assert len(first) == 2 and set(operators) == {0, 1}
    kept = dict(operators)
    learned = [op.learner.theta.copy() for op in kept.values()]
    run_condition(env_cfg, cae_checkpoint, 2, 0, 1, operators=operators)
    assert all(operators[i] is kept[i] for i in kept)  # the same participants, not new ones
    assert any(
        not np.array_equal(op.learner.theta, before)
        for op, before in zip(kept.values(), learned, strict=True)
    )
