"""The HARMONIC-style Feed dataset (`lerobot_latent.studies.harmonic`): the kept trials of a separate
simulated population using shared autonomy, with the scripted Feed demonstrations' features."""

import dataclasses

import draccus
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_latent.foundations.operator_contract import default_operator_config
from lerobot_latent.operators import ExpertOperatorConfig
from lerobot_latent.recording.commit import read_commit
from lerobot_latent.recording.episodes import GOAL, dataset_features
from lerobot_latent.studies import eating, harmonic
from lerobot_latent.studies.eating import EatingSettings, assist_checkpoints, feed_env_config
from lerobot_latent.studies.harmonic import HarmonicSettings, read_trial_log, record_harmonic
from lerobot_latent.studies.study import StudyConfig
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig
from lerobot_latent.training.trainer import train_latent_policy

#: 2 participants × 1 recorded trial in two levels: High Assist with the study's 15 s, and No Assist cut to
#: 0.5 s, in which nobody can reach a morsel (so some trials are certainly dropped).
SETTINGS = HarmonicSettings(participants=2, familiarization=0, trials=1)
VECTORS = (OBS_STATE, OBS_ENV_STATE, ACTION, GOAL)


def tiny_levels(output_dir):
    checkpoints = assist_checkpoints(output_dir, default_operator_config())
    levels = {}
    for level, seconds in (("high_assist", 15.0), ("no_assist", 0.5)):
        path, modes = checkpoints[level]
        levels[level] = (feed_env_config(default_operator_config(), modes, 2, seconds), path)
    return levels


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("harmonic")
    levels = tiny_levels(out)
    return record_harmonic(out / "datasets" / harmonic.HARMONIC_NAME, levels, SETTINGS), levels


def frames(dataset: LeRobotDataset) -> dict[str, np.ndarray]:
    table = dataset.hf_dataset.with_format("numpy")
    return {key: np.stack(table[key]) for key in (*VECTORS, "episode_index", "frame_index")}


def test_the_dataset_has_the_scripted_feed_features_and_semantics(recorded):
    dataset, _ = recorded
    scripted = RobosuiteFeedConfig()
    env = scripted.make_env()
    observation, _ = env.reset(seed=0)
    expected = dataset_features(scripted, env, scripted.make_demonstrator(), observation)
    for key in VECTORS:
        got = dataset.features[key]
        assert (got["dtype"], tuple(got["shape"]), got["names"]) == (
            expected[key]["dtype"],
            tuple(expected[key]["shape"]),
            expected[key]["names"],
        )
    assert dataset.fps == scripted.fps and dataset.meta.robot_type == scripted.robot_type
    data = frames(dataset)
    space = env.action_space
    assert np.all(data[ACTION] >= space.low) and np.all(data[ACTION] <= space.high)
    assert np.all(data[ACTION][:, 7] == 0.0)  # the gripper button, never pressed in Feed
    # action entries 0-6 are the velocities of state entries 0-6 (what relabeling and the trainer assume)
    same = data["episode_index"][1:] == data["episode_index"][:-1]
    moved = (data[OBS_STATE][1:, :7] - data[OBS_STATE][:-1, :7])[same]
    commanded = data[ACTION][:-1, :7][same] / dataset.fps
    assert np.abs(moved - commanded).max() < 0.2 * np.abs(commanded).max()
    env.close()


def test_only_successful_trials_are_kept_each_as_one_episode(recorded):
    dataset, _ = recorded
    log = read_trial_log(dataset.root)
    assert [(t["participant"], t["level"]) for t in log] == [
        (2000, "high_assist"),
        (2000, "no_assist"),
        (2001, "high_assist"),
        (2001, "no_assist"),
    ]
    kept = [t for t in log if t["success"]]
    assert not any(t["success"] for t in log if t["level"] == "no_assist")  # 0.5 s: none can succeed
    assert len(kept) >= 1 and dataset.num_episodes == len(kept)
    assert [t["episode_index"] for t in kept] == list(range(len(kept)))
    assert all(t["episode_index"] is None for t in log if not t["success"])
    data = frames(dataset)
    lengths = np.bincount(data["episode_index"])
    assert lengths.tolist() == [t["steps"] for t in kept]
    env = RobosuiteFeedConfig().make_env().unwrapped
    for episode, trial in enumerate(kept):
        assert trial["done_pressed"]
        last = data[OBS_STATE][data["episode_index"] == episode][-1]
        goal = data[GOAL][data["episode_index"] == episode][-1]
        tip = env.end_effectors(last[None])[0, 1]
        assert np.linalg.norm(tip[:2] - goal[1:3]) <= env.task_env.success_radius + 1e-4
    env.close()


def test_the_population_is_disjoint_from_every_study_and_the_validation_population(recorded):
    dataset, _ = recorded
    population = set(HarmonicSettings().participant_seeds())
    for quick in (False, True):
        cfg = StudyConfig(quick=quick)
        assert not population & set(cfg.eating.participant_seeds(cfg.seed))
        assert not population & set(range(cfg.seed, cfg.seed + cfg.cooking.participants))
        assert not population & set(range(cfg.seed, cfg.seed + cfg.grasp.participants))
        used = StudyConfig(quick=quick, eating=EatingSettings(data="harmonic")).eating.harmonic
        assert not set(used.participant_seeds()) & set(cfg.eating.participant_seeds(cfg.seed))
    assert not population & set(range(1000, 1005))  # scripts/eating_recipe.py --seed=1000
    # the recorded trials were those of the population's participants
    assert {t["participant"] for t in read_trial_log(dataset.root)} == set(SETTINGS.participant_seeds())
    with pytest.raises(ValueError, match="--eating.harmonic.seed=5.*shares participants"):
        StudyConfig(eating=EatingSettings(data="harmonic", harmonic=HarmonicSettings(seed=5)))
    with pytest.raises(ValueError, match="--eating.harmonic.seed=2000.*shares participants"):
        StudyConfig(seed=1998, eating=EatingSettings(data="harmonic"))
    cfg = draccus.parse(
        StudyConfig, args=["--eating.data=harmonic", "--eating.harmonic.participants=3", "--quick=true"]
    )
    assert cfg.eating.data == "harmonic" and cfg.eating.harmonic.participants == 3  # (a flag beats --quick)
    assert cfg.eating.harmonic.trials == 3 and cfg.eating.harmonic.seed == 2000
    with pytest.raises(ValueError, match="--eating.data must be one of"):
        StudyConfig(eating=EatingSettings(data="human"))
    with pytest.raises(ValueError, match="--eating.harmonic.participants"):
        StudyConfig(eating=EatingSettings(data="harmonic", harmonic=HarmonicSettings(participants=0)))


def test_the_study_records_it_with_the_learning_population_whatever_its_operator(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(eating, "record_harmonic", lambda root, levels, _: calls.append((root, levels)))
    checkpoints = assist_checkpoints(tmp_path, ExpertOperatorConfig())
    settings = EatingSettings(data="harmonic", time_limit_s=7.0)
    eating.eating_demonstrations(tmp_path, settings, checkpoints, seed=0)
    ((root, levels),) = calls
    assert root == tmp_path / "datasets" / "robosuite_feed_harmonic"
    assert list(levels) == list(eating.ASSIST_LEVELS)
    for level, (env_cfg, path) in levels.items():
        assert path == checkpoints[level][0] and env_cfg.num_modes == checkpoints[level][1]
        assert env_cfg.operator.type == "rational" and env_cfg.episode_length == 7.0 * env_cfg.fps


def test_a_cvae_trains_on_it_with_the_study_recipe(recorded):
    dataset, _ = recorded
    config = EatingSettings().cvae_config()  # relabeling on, as the study trains
    result = train_latent_policy(config, dataset, steps=30, seed=0, progress=False)
    assert np.isfinite(result.metrics["test_mse"]) and result.metrics["n_train"] > 0


def test_an_interrupted_recording_resumes_to_the_uninterrupted_dataset(recorded, tmp_path, monkeypatch):
    dataset, levels = recorded
    root = tmp_path / "datasets" / harmonic.HARMONIC_NAME
    commits = []
    real_commit = harmonic.commit

    def commit_then_die(ds, attempts, recorder):
        if attempts == 3:  # participant 2001's High Assist session: saved and logged, not committed
            raise KeyboardInterrupt
        commits.append(attempts)
        real_commit(ds, attempts, recorder)

    monkeypatch.setattr(harmonic, "commit", commit_then_die)
    with pytest.raises(KeyboardInterrupt):
        record_harmonic(root, levels, SETTINGS)
    assert read_commit(root)["attempts"] == 2 and commits == [0, 1, 2]
    monkeypatch.setattr(harmonic, "commit", real_commit)
    resumed = record_harmonic(root, levels, SETTINGS)
    assert read_trial_log(resumed.root) == read_trial_log(dataset.root)
    ours, theirs = frames(resumed), frames(dataset)
    for key in ours:
        np.testing.assert_array_equal(ours[key], theirs[key])
    with pytest.raises(ValueError, match="resume with the same"):
        record_harmonic(root, levels, dataclasses.replace(SETTINGS, trials=2))
