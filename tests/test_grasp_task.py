"""The Grasp task (`robosuite_grasp`): objects, style spectrum, success check, demonstrator, recording."""

import os

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import robosuite  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

import robosuite_tasks  # noqa: E402, F401
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.tasks.robosuite import GRASP_VARIANTS, RobosuiteGraspConfig  # noqa: E402
from robosuite_tasks.grasp import GRIPPER_OPEN  # noqa: E402
from robosuite_tasks.grasp_demonstrator import GraspDemonstrator  # noqa: E402
from robosuite_tasks.grasp_objects import DESIGNS, GraspSpectrum  # noqa: E402
from robosuite_tasks.grasping import GraspingEnv  # noqa: E402

GYM_ID = "robosuite_tasks/Grasp-v0"


def make_env(variant: str, style: float | None = None, **kwargs) -> gym.Env:
    """A Grasp env whose hidden style is `style` in every episode (random if None)."""
    if style is not None:
        kwargs["style_range"] = (style, style)
    return gym.make(GYM_ID, task_variant=variant, episode_length=110, **kwargs)


def run_episode(env, demonstrator, seed: int, plan_style: float | None = None) -> list[dict]:
    """One demonstration; with `plan_style` the demonstrator grasps at that style instead of the goal's."""
    observation, info = env.reset(seed=seed)
    task_env = env.unwrapped.task_env
    goal_style = task_env.style
    if plan_style is not None:
        task_env.style = plan_style
    demonstrator.reset(env, observation, info, np.random.default_rng(seed))
    task_env.style = goal_style
    infos, done = [], False
    while not done:
        observation, _, terminated, truncated, info = env.step(demonstrator.act(observation))
        infos.append(info)
        done = terminated or truncated
    return infos


def test_variants_of_the_config_match_the_objects():
    assert GRASP_VARIANTS == tuple(sorted(DESIGNS)) == robosuite.make("Grasp").variants


def test_unknown_variant_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"task_variant='hammer'.*\['bottle', 'drill', 'spray'\]"):
        RobosuiteGraspConfig(task_variant="hammer")
    with pytest.raises(ValueError, match=r"'hammer'.*\['bottle', 'drill', 'spray'\]"):
        robosuite.make("Grasp", task_variant="hammer")


def test_spectrum_maps_style_to_height_and_back():
    for design in DESIGNS.values():
        spectrum = design.spectrum
        for style in np.linspace(-1, 1, 9):
            assert spectrum.style(spectrum.height(style)) == pytest.approx(style)
        assert spectrum.style(spectrum.heights[0] - 0.05) == -1.0 and spectrum.style(1.0) == 1.0
    with pytest.raises(ValueError, match="increase from -1 to 1"):
        GraspSpectrum(styles=(-1.0, 0.5), heights=(0.0, 0.1), pitches=(0.0, 0.0), regions=((1.0, "x"),))


@pytest.mark.parametrize("variant", GRASP_VARIANTS)
def test_env_resets_and_steps_headless(variant):
    env = make_env(variant)
    observation, info = env.reset(seed=0)
    task_env = env.unwrapped.task_env
    assert observation["environment_state"].shape == (7,)
    assert len(task_env.task_state_names) == 7 and task_env.task_state_names[0] == f"{variant}_x"
    # The object stands upright at the start, and the gripper is open and empty.
    np.testing.assert_allclose(observation["environment_state"][3:], [1, 0, 0, 0], atol=1e-6)
    assert observation["agent_pos"][7] == pytest.approx(0.08, abs=1e-3) and not info["grasped"]
    assert info["goal"].shape == (1,) and -1 <= info["goal"][0] <= 1 and variant in info["task"]
    for _ in range(5):
        observation, _, _, _, info = env.step(np.zeros(8, dtype=np.float32))
    assert env.observation_space.contains(observation) and not info["is_success"]
    assert set(info) >= {"achieved_style", "style_error", "grasped", "lift"}
    env.close()


def test_bad_action_is_refused_before_the_simulation_is_touched():
    env = make_env("drill")
    env.reset(seed=0)
    before = env.unwrapped.task_env.sim.get_state().flatten().copy()
    for action in (np.zeros(7), np.r_[np.zeros(7), np.inf]):
        with pytest.raises(ValueError):
            env.step(action)
    np.testing.assert_array_equal(env.unwrapped.task_env.sim.get_state().flatten(), before)
    env.close()


@pytest.mark.parametrize(("variant", "style"), [("bottle", 0.95), ("drill", -0.95), ("spray", 0.95)])
def test_demonstrator_succeeds_near_the_ends_of_the_spectrum(variant, style):
    env = make_env(variant, style)
    infos = run_episode(env, GraspDemonstrator(), seed=3)
    env.close()
    last = infos[-1]
    assert last["is_success"], (variant, style, last)
    assert last["grasped"] and last["lift"] >= 0.1 and last["style_error"] <= 0.1


def test_grasp_holds_by_friction_alone_on_the_shared_empty_gripper_base():
    env = make_env("drill", style=0.0)
    task_env = env.unwrapped.task_env
    assert isinstance(task_env, GraspingEnv) and not task_env.grasp_assist
    infos = run_episode(env, GraspDemonstrator(), seed=4)
    # No weld in the model and nothing held by the assist, yet the object is lifted and held.
    assert task_env.sim.model._model.neq == 0 and task_env.graspables == [] and task_env.held == -1
    env.close()
    assert infos[-1]["is_success"] and infos[-1]["grasped"] and infos[-1]["lift"] >= 0.1


def test_grasp_at_the_wrong_style_is_rejected():
    env = make_env("drill", style=-0.6)
    infos = run_episode(env, GraspDemonstrator(), seed=5, plan_style=0.2)
    env.close()
    last = infos[-1]
    # Held and lifted, but by the housing instead of the base: the style check alone fails.
    assert last["grasped"] and last["lift"] >= 0.1
    assert last["achieved_style"] == pytest.approx(0.2, abs=0.05) and last["style_error"] > 0.2
    assert not any(info["is_success"] for info in infos)


def test_lift_that_is_too_low_is_rejected():
    env = make_env("bottle", style=0.0)
    infos = run_episode(env, GraspDemonstrator(lift_range=(0.05, 0.06)), seed=6)
    env.close()
    assert infos[-1]["grasped"] and 0.04 < infos[-1]["lift"] < 0.1
    assert not any(info["is_success"] for info in infos)


def test_success_needs_the_hold_time_and_ends_when_the_object_is_dropped():
    env = make_env("spray", style=-0.3)
    infos = run_episode(env, GraspDemonstrator(), seed=7)
    assert infos[-1]["is_success"]
    held = [info["grasped"] and info["lift"] >= 0.1 and info["style_error"] <= 0.2 for info in infos]
    first_success = [info["is_success"] for info in infos].index(True)
    assert first_success - held.index(True) == 20 - 1  # 1 s at 20 Hz, counting the first held step
    for _ in range(20):  # the arm holds still and the gripper opens
        *_, info = env.step(np.r_[np.zeros(7), GRIPPER_OPEN].astype(np.float32))
    env.close()
    assert not info["grasped"] and info["lift"] < 0.05 and not info["is_success"]


def test_recorded_dataset_loads_with_the_style_as_goal(tmp_path):
    root = tmp_path / "grasp"
    cfg = RecordConfig(
        env=RobosuiteGraspConfig(task_variant="bottle"),
        dataset=DatasetRecordConfig(repo_id="local/grasp", root=str(root), num_episodes=2),
        seed=9,
    )
    record_dataset(cfg)
    dataset = LeRobotDataset("local/grasp", root=root)
    assert dataset.num_episodes == 2 and dataset.num_frames == 220
    assert dataset.features["observation.state"]["shape"] == (8,)
    assert dataset.features["action"]["shape"] == (8,)
    assert dataset.features["observation.environment_state"]["shape"] == (7,)
    assert dataset.features["goal"]["names"] == ["style"]
    frame = dataset[0]
    assert (
        frame["task"].startswith("grasp the water bottle") and -1 <= float(frame["goal"].reshape(-1)[0]) <= 1
    )
    # The gripper button opens during the reach and closes on the object.
    buttons = np.array(dataset.hf_dataset["action"])[:110, 7]
    assert buttons[0] == -1 and buttons[-1] == 1
