"""The `la_sa` policy: the blend's end points, the belief as a decoder condition, training on Feed,
safe loading, and commands within the limits."""

import os

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import draccus  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from lerobot.policies.factory import get_policy_class  # noqa: E402
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE  # noqa: E402

import lerobot_policy_latent_action  # noqa: E402, F401
from lerobot_latent.foundations.operator_contract import default_operator_config  # noqa: E402
from lerobot_latent.policies.la_sa import OBS_BELIEF, LaSaConfig, LaSaPolicy  # noqa: E402
from lerobot_latent.policies.la_sa.tracking import GoalTracker, confidence  # noqa: E402
from lerobot_latent.policies.latent_action import LatentActionPolicy  # noqa: E402
from lerobot_latent.policies.latent_action.configuration_latent_action import OBS_LATENT  # noqa: E402
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.studies.eating import (  # noqa: E402
    CONDITIONS,
    EatingSettings,
    feed_env_config,
    train_aligned_cvae,
)
from lerobot_latent.studies.rollouts import run_condition  # noqa: E402
from lerobot_latent.studies.study import StudyConfig  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig  # noqa: E402
from lerobot_latent.training.data import load_columns  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402


@pytest.fixture(scope="module")
def feed(tmp_path_factory):
    """Three short Feed demonstrations, an la_sa policy trained on them for a few steps, saved."""
    root = tmp_path_factory.mktemp("la_sa")
    dataset = record_dataset(
        RecordConfig(
            env=RobosuiteFeedConfig(episode_length=40),
            dataset=DatasetRecordConfig(repo_id="local/feed", root=str(root / "feed"), num_episodes=3),
        )
    )
    result = train_latent_policy(
        LaSaConfig(latent_dim=2, gripper_action_index=7), dataset, steps=30, batch_size=32, progress=False
    )
    path = root / "model"
    for part in (result.policy, result.preprocessor, result.postprocessor):
        part.save_pretrained(path)
    return dataset, result, path


def loaded(path, **fields) -> LaSaPolicy:
    policy = get_policy_class("la_sa").from_pretrained(path)
    for name, value in fields.items():
        setattr(policy.config, name, value)
    policy.reset()
    return policy


def frames(feed, stick: float = 0.8, rows=(5, 25, 45)) -> dict:
    """Normalized batch of some demonstration frames with a stick input."""
    dataset, result, _ = feed
    raw = load_columns(dataset, [OBS_STATE, OBS_ENV_STATE])
    batch = {key: value[list(rows)] for key, value in raw.items()}
    batch[OBS_LATENT] = torch.full((len(rows), 2), stick)
    return result.preprocessor(batch)


def confident(policy: LaSaPolicy, rows: int, goal: int) -> None:
    """Set every row's belief to certainty in `goal`, kept by the update (β = 0, no floor)."""
    policy.config.belief_rationality = 0.0
    policy.config.belief_floor = 0.0
    policy.tracker = GoalTracker(policy.config.assistance_config())
    belief = np.zeros((rows, policy.config.num_goals))
    belief[:, goal] = 1.0
    policy.tracker.belief = belief
    policy.tracker.last_point = np.full((rows, 3), np.nan)


def test_training_on_feed_and_safe_loading(feed):
    dataset, result, path = feed
    assert np.isfinite(result.metrics["train_mse"]) and np.isfinite(result.metrics["test_mse"])
    policy = loaded(path)
    assert isinstance(policy, LaSaPolicy) and policy.config.type == "la_sa"
    saved = result.policy.state_dict()
    assert saved.keys() == policy.state_dict().keys()
    assert all(torch.equal(saved[key], value) for key, value in policy.state_dict().items())
    # the decoder's input: the stick, the state and the belief
    assert policy.model.decoder[0].in_features == 2 + 8 + 3


def test_demonstration_beliefs_end_on_the_demonstrated_goal(feed):
    dataset, result, _ = feed
    columns = dataset.hf_dataset.select_columns(["index", "episode_index", "goal"]).with_format("numpy")[:]
    beliefs = result.policy.demo_beliefs.numpy()
    for episode in np.unique(columns["episode_index"]):
        last = columns["index"][columns["episode_index"] == episode].max()
        goal = int(np.asarray(columns["goal"][last]).reshape(-1)[0])
        assert np.argmax(beliefs[last]) == goal
        assert beliefs[last].max() > 0.5  # 2 s of a demonstration: most of the mass


def test_the_blend_is_phi_at_alpha_zero_and_the_assistance_at_alpha_one(feed):
    batch = frames(feed)
    policy = loaded(feed[2], assistance="no_assist")
    confident(policy, 3, goal=1)
    blended = policy.select_action(batch)
    phi = LatentActionPolicy.select_action(
        policy, {**batch, OBS_BELIEF: torch.as_tensor(policy.tracker.belief)}
    )
    assert torch.equal(blended, phi)

    policy = loaded(feed[2], assistance="full_assist")
    confident(policy, 3, goal=1)
    blended = policy.select_action(batch).double()
    np.testing.assert_allclose(policy.assist_alpha, 1.0)
    scale, offset = policy.action_affine
    command = (blended - offset) / scale
    raw = {
        key: policy.raw_rows(batch, key, affine)
        for key, affine in ((OBS_STATE, policy.state_affine), (OBS_ENV_STATE, policy.goal_affine))
    }
    assist = policy.tracker.assistance(
        raw[OBS_STATE], raw[OBS_ENV_STATE], policy.tracker.belief, np.ones(3, bool)
    )
    np.testing.assert_allclose(command[:, :7].numpy(), assist, atol=1e-5)
    assert np.abs(assist).max() > 1e-3  # the assistance moves the arm
    phi_command = (phi.double() - offset) / scale
    np.testing.assert_allclose(
        command[:, 7].numpy(), phi_command[:, 7].numpy(), atol=1e-5
    )  # the gripper: φ's


def test_the_belief_conditions_the_decoder(feed):
    batch = frames(feed)
    policy = loaded(feed[2], assistance="no_assist")
    outputs = []
    for goal in range(3):
        confident(policy, 3, goal)
        outputs.append(policy.select_action(batch))
    assert not torch.allclose(outputs[0], outputs[1]) and not torch.allclose(outputs[1], outputs[2])


def test_confidence_is_zero_when_uniform_and_one_when_certain():
    beliefs = np.array([[1 / 3, 1 / 3, 1 / 3], [1.0, 0.0, 0.0], [0.6, 0.2, 0.2]])
    for kind in ("max", "entropy"):
        value = confidence(beliefs, kind)
        np.testing.assert_allclose(value[:2], [0.0, 1.0], atol=1e-12)
        assert 0 < value[2] < 1


def test_commands_are_finite_and_within_limits(feed):
    _, result, path = feed
    policy = loaded(path, assistance="full_assist")
    limits = result.postprocessor.steps[1]
    low, high = torch.tensor(limits.action_min), torch.tensor(limits.action_max)
    batch = frames(feed, stick=1.0, rows=range(0, 120, 4))
    batch[OBS_STATE] = batch[OBS_STATE] * 50.0  # far from the demonstrations
    batch[OBS_STATE][0, 0] = torch.nan
    for _ in range(5):  # the belief grows confident as the (same) frames repeat
        command = result.postprocessor(policy.select_action(batch))
        assert torch.isfinite(command).all()
        assert (command >= low - 1e-6).all() and (command <= high + 1e-6).all()
        assert torch.equal(command[0], torch.zeros(8).clamp(low, high))  # the non-finite row: zero command


def test_settings_that_cannot_work_are_refused():
    with pytest.raises(ValueError, match="cae or cvae"):
        LaSaConfig(model="ae")
    with pytest.raises(ValueError, match="observation.belief"):
        LaSaConfig(condition_keys=[OBS_STATE])
    with pytest.raises(ValueError, match="guard"):
        LaSaConfig(guard="return", guard_task="robosuite_feed")
    with pytest.raises(ValueError, match="assistance"):
        LaSaConfig(assistance="most")
    with pytest.raises(ValueError, match="entropy_weight"):
        LaSaConfig(entropy_weight=-1.0)


def test_the_eating_study_adds_la_sa_only_when_asked(feed, tmp_path):
    assert EatingSettings().conditions == CONDITIONS and "la_sa" not in CONDITIONS
    settings = draccus.parse(EatingSettings, args=["--extra_conditions=[la_sa]"])
    assert settings.conditions == (*CONDITIONS, "la_sa")
    with pytest.raises(ValueError, match="extra_conditions"):
        StudyConfig(study="eating", eating=EatingSettings(extra_conditions=["guess"]))
    config = settings.la_sa_config()
    assert (config.model, config.latent_dim, config.relabel_copies) == ("cvae", 2, settings.relabel_copies)

    # the condition's checkpoint at a quick size: trained on Feed, aligned at the uniform belief, then
    # one simulated participant's trial through LeRobot's rollout
    tiny = EatingSettings(train_steps=20, relabel_copies=0, extra_conditions=["la_sa"])
    path, trained = train_aligned_cvae(tmp_path, tiny, feed[0], seed=0, name="la_sa")
    assert trained["alignment"]["error_after_deg"] <= trained["alignment"]["error_before_deg"]
    assert isinstance(get_policy_class("la_sa").from_pretrained(path), LaSaPolicy)
    env_cfg = feed_env_config(default_operator_config(), num_modes=1, axes=2, time_limit_s=1.0)
    (trial,) = run_condition(env_cfg, path, participants=1, familiarization=0, trials=1)
    assert trial.completion_time_s > 0 and np.isfinite(trial.path).all()


def test_a_branch_probes_from_row_0_and_leaves_the_policy_unchanged(feed):
    batch = frames(feed)
    policy = loaded(feed[2])
    policy.select_action(batch)
    policy.select_action(batch)
    belief = policy.tracker.belief.copy()
    branch = policy.branch(4)
    assert np.array_equal(branch.tracker.belief, np.repeat(belief[:1], 4, axis=0))
    probe = {key: batch[key][:1].repeat(4, 1) for key in (OBS_STATE, OBS_ENV_STATE, OBS_LATENT)}
    branch.select_action(probe)
    assert np.array_equal(policy.tracker.belief, belief)
    with pytest.raises(ValueError, match="one mode"):
        policy.branch(2, mode=1)
