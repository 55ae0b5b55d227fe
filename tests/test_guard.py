"""The guard (`--policy.guard`, docs/guard.md): familiarity → α with a ramp that does not chatter, the
blend with the `end_effector` and `return` fallbacks, the same command on both control paths, and
checkpoints (old ones unchanged, malformed guards refused)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from safetensors.torch import load_file, save_file

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.coverage import StateCoverage
from lerobot_latent.foundations.checkpoint_files import CheckpointError
from lerobot_latent.policies.end_effector import EndEffectorConfig, EndEffectorPolicy
from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.latent_action.guard import follow, in_control, ramp
from lerobot_latent.studies.rollouts import measure
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.teleop.session import announce_hand_over
from lerobot_latent.training.trainer import train_latent_policy
from tests.test_pre_restructure_fixture import FIXTURE, assert_same_commands, commands

DIM = 5  # planar_sine's 5-joint arm: state = joint angles, action = joint velocities


def demonstrations(rng: np.random.Generator, episodes: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Straight joint-space paths from near one posture toward random ends (like scripted demos)."""
    states, index = [], []
    for e in range(episodes):
        start = np.array([1.2, 0.5, -0.3, -0.4, -0.6]) + rng.normal(0, 0.05, DIM)
        states.append(np.linspace(start, start + rng.uniform(-0.5, 0.5, DIM), 40))
        index.append(np.full(40, e))
    return np.concatenate(states), np.concatenate(index)


def guarded_checkpoint(directory: Path, guard: str, **fields) -> tuple[Path, np.ndarray]:
    """A cVAE (untrained weights) with a fitted guard, saved with its processors; and its states."""
    states, episodes = demonstrations(np.random.default_rng(0))
    config = LatentActionConfig(
        model="cvae",
        latent_dim=2,
        guard=guard,
        guard_robot="planar",
        guard_modes=[["x", "y"], ["theta", ""]],
        guard_task="planar_sine" if guard == "return" else None,
        input_features={"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(DIM,))},
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(DIM,))},
        **fields,
    )
    ones = torch.ones(DIM)
    stats = {
        "observation.state": {"mean": torch.tensor(states.mean(0)).float(), "std": 0.3 * ones},
        "action": {"mean": 0.01 * ones, "std": 0.2 * ones, "min": -ones, "max": ones},
    }
    torch.manual_seed(0)
    policy = LatentActionPolicy(config, dataset_stats=stats)
    policy.fit_guard(states, episodes)
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    for item in (policy, pre, post):
        item.save_pretrained(directory)
    return directory, states


def alphas_at(novelties: list[float], threshold: float, play: float) -> np.ndarray:
    """α over a sequence of novelties, from α = 1, with the default ramp and rate limit."""
    alpha, out = 1.0, []
    for novelty in novelties:
        alpha = follow(alpha, ramp(novelty, threshold, 0.5, 1.0), play=play, max_change=0.1)
        out.append(alpha)
    return np.array(out)


@pytest.mark.parametrize("centre", [0.75, 1.0])  # the ramp's midpoint (the hand-over), the threshold
def test_the_ramp_does_not_chatter_for_states_oscillating_at_the_threshold(centre):
    threshold = 2.0
    wobble = [threshold * (centre + (0.04 if step % 2 else -0.04)) for step in range(200)]
    alpha = alphas_at(wobble, threshold, play=0.2)
    changes = np.diff(np.concatenate([[1.0], alpha]))
    assert np.abs(changes).max() <= 0.1 + 1e-12  # the rate limit
    assert not changes[20:].any()  # settled (a full hand-over takes 10 steps): α no longer moves
    owners = [in_control(a) for a in alpha]
    assert sum(a != b for a, b in zip(owners, owners[1:], strict=False)) <= 1
    # Without the play (hysteresis) the same states make α move at every step...
    assert np.count_nonzero(np.diff(alphas_at(wobble, threshold, play=0.0))) > 150
    # ...and a wobble wider than the play is still held to the rate limit.
    wide = [threshold * (0.75 + (0.2 if step % 2 else -0.2)) for step in range(50)]
    assert np.abs(np.diff(alphas_at(wide, threshold, play=0.2))).max() <= 0.1 + 1e-12


def test_the_ramp_settles_on_exactly_one_and_zero():
    alpha = 0.0
    for _ in range(12):
        alpha = follow(alpha, 1.0, play=0.2, max_change=0.1)
    assert alpha == 1.0
    for _ in range(12):
        alpha = follow(alpha, 0.0, play=0.2, max_change=0.1)
    assert alpha == 0.0
    assert [ramp(v, 2.0, 0.5, 1.0) for v in (0.0, 1.0, 1.5, 2.0, np.inf)] == [1.0, 1.0, 0.5, 0.0, 0.0]


def test_alpha_is_one_on_training_states_and_falls_to_zero_far_away(tmp_path):
    path, states = guarded_checkpoint(tmp_path / "ckpt", "return")
    controller = LatentController.from_pretrained(path)
    z = np.array([0.6, -0.3])
    for q in states[::37]:
        controller.reset()
        controller.step(z, q)
        assert controller.guard_alpha == 1.0
    # Walking away from the data: α falls, at most 0.1 per step, to exactly 0, and comes back near it.
    controller.reset()
    start, far = states[5], states[5] + np.array([1.5, -1.5, 1.5, -1.5, 1.5])
    alphas = [(controller.step(z, q), controller.guard_alpha)[1] for q in np.linspace(start, far, 30)]
    alphas += [(controller.step(z, far), controller.guard_alpha)[1] for _ in range(10)]
    assert alphas[0] == 1.0 and alphas[-1] == 0.0
    assert np.all(np.abs(np.diff(alphas)) <= 0.1 + 1e-12)
    back = [(controller.step(z, states[5]), controller.guard_alpha)[1] for _ in range(12)]
    assert back[-1] == 1.0


@pytest.mark.parametrize("guard", ["end_effector", "return"])
def test_both_control_paths_give_the_same_guarded_command(tmp_path, guard):
    path, states = guarded_checkpoint(tmp_path / "ckpt", guard)
    checkpoint = load_checkpoint(path)
    controller = LatentController.from_checkpoint(checkpoint)
    policy = checkpoint.policy
    policy.reset()
    rng = np.random.default_rng(1)
    far = states[100] + np.array([1.2, -1.0, 0.8, -0.6, 0.4])
    path_states = np.concatenate([np.linspace(states[100], far, 25), np.linspace(far, states[100], 25)])
    alphas, modes = [], []
    for step, q in enumerate(path_states):
        z = rng.uniform(-1, 1, 2) * (0.0 if step % 11 == 0 else 1.0)  # some steps inside the deadband
        buttons = np.array([0.0, 1.0 if step in (12, 13, 30) else 0.0, 0.0])  # mode presses
        expected = controller.step(z, q, buttons=buttons)
        batch = checkpoint.preprocessor(
            {
                "observation.state": torch.tensor(q, dtype=torch.float32),
                "observation.latent": torch.tensor(z, dtype=torch.float32),
                "observation.buttons": torch.tensor(buttons, dtype=torch.float32),
            }
        )
        got = checkpoint.postprocessor(policy.select_action(batch))[0].double().numpy()
        np.testing.assert_allclose(got, expected, atol=2e-5, err_msg=f"step {step}")
        assert abs(policy.guard_alpha[0] - controller.guard_alpha) < 1e-6
        assert np.all(np.isfinite(got)) and np.all(np.abs(got) <= 1.0)
        alphas.append(controller.guard_alpha)
        switcher = controller._guard.fallback.policy.switcher if guard == "end_effector" else None
        if switcher is not None and len(switcher.mode):  # the fallback runs only while α < 1
            modes.append(int(switcher.mode[0]))
    assert min(alphas) == 0.0 and alphas[0] == 1.0 and alphas[-1] == 1.0  # handed over and back
    if guard == "end_effector":
        assert set(modes) == {0, 1}  # the mode button switched the fallback's mode


def test_the_end_effector_fallback_is_the_end_effector_policy_when_alpha_is_zero(tmp_path):
    path, states = guarded_checkpoint(tmp_path / "ckpt", "end_effector")
    checkpoint = load_checkpoint(path)
    features = checkpoint.policy.config
    ee_config = EndEffectorConfig(
        robot="planar",
        modes=[["x", "y"], ["theta", ""]],
        input_features={"observation.state": features.input_features["observation.state"]},
        output_features=dict(features.output_features),
    )
    reference = EndEffectorPolicy(ee_config)
    policy = checkpoint.policy
    policy.reset()
    reference.reset()
    rng = np.random.default_rng(2)
    far = states[0] + 2.0
    for step in range(30):
        q = far + rng.normal(0, 0.02, DIM)
        z = rng.uniform(0.2, 1.0, 2) * rng.choice([-1, 1], 2)
        buttons = np.array([0.0, 1.0 if step == 10 else 0.0, 0.0])
        observation = {
            "observation.state": torch.tensor(q, dtype=torch.float32)[None],
            "observation.latent": torch.tensor(z, dtype=torch.float32)[None],
            "observation.buttons": torch.tensor(buttons, dtype=torch.float32)[None],
        }
        got = checkpoint.postprocessor(policy.select_action(checkpoint.preprocessor(dict(observation))))
        expected = reference.select_action(observation).clamp(-1.0, 1.0)
        assert policy.guard_alpha[0] == 0.0
        np.testing.assert_allclose(got.numpy(), expected.numpy(), atol=2e-5, err_msg=f"step {step}")
    assert reference.switcher.mode[0] == 1  # the press switched both


def test_the_return_fallback_moves_toward_the_nearest_demonstrated_state(tmp_path):
    path, states = guarded_checkpoint(tmp_path / "ckpt", "return", guard_return_s=1.0)
    controller = LatentController.from_pretrained(path)
    coverage = StateCoverage(*demonstrations(np.random.default_rng(0)))
    q = states[200] + np.array([0.9, -0.7, 0.8, -0.6, 0.5])
    novelty = [coverage.novelty(q)[0]]
    for _ in range(60):
        command = controller.step(np.array([0.0, 1.0]), q)  # full deflection, any direction
        nearest = states[np.argmin(np.linalg.norm((states - q) / coverage.std, axis=1))]
        if controller.guard_alpha == 0.0:
            assert command @ (nearest - q) > 0
        q = q + command * 0.05
        novelty.append(coverage.novelty(q)[0])
    assert novelty[-1] < coverage.threshold < novelty[0]
    # Half deflection moves half as fast (within the limits); a stick inside the deadband does not move.
    controller.reset()
    far = states[200] + 0.6
    full = controller.step(np.array([1.0, 0.0]), far)
    assert controller.guard_alpha == 0.0 and np.abs(full).max() < 1.0
    controller.reset()
    half = controller.step(np.array([0.0, 0.5]), far)
    np.testing.assert_allclose(half, 0.5 * full, atol=1e-12)
    assert not controller.step(np.array([0.01, 0.0]), far).any()


def test_a_checkpoint_saved_before_the_guard_has_none_and_gives_the_same_commands():
    checkpoint = load_checkpoint(FIXTURE / "run" / "pretrained_model")
    assert checkpoint.policy.config.guard == "off" and checkpoint.policy.guard_model is None
    saved = json.loads((FIXTURE / "expected.json").read_text())
    expected = {
        name: np.array([[float.fromhex(v) for v in row] for row in saved[name]])
        for name in ("controller", "select_action")
    }
    assert_same_commands(commands(checkpoint), expected)


def test_a_malformed_guard_is_refused_at_load(tmp_path):
    path, _ = guarded_checkpoint(tmp_path / "ckpt", "end_effector")
    weights = load_file(path / "model.safetensors")
    bad = tmp_path / "bad"
    shutil.copytree(path, bad)
    save_file(
        {**weights, "guard_model.threshold": torch.tensor(-1.0, dtype=torch.float64)},
        bad / "model.safetensors",
    )
    with pytest.raises(CheckpointError, match="threshold must be positive|std, scale and threshold"):
        load_checkpoint(bad)
    with pytest.raises(ValueError, match="guard"):
        LatentActionPolicy.from_pretrained(bad)
    config = json.loads((path / "config.json").read_text())
    (bad / "config.json").write_text(json.dumps({**config, "guard_states": 0}))
    shutil.copy(path / "model.safetensors", bad / "model.safetensors")
    with pytest.raises(CheckpointError, match="guard_model.states"):
        load_checkpoint(bad)


def test_both_trainers_fit_the_same_familiarity_model(tmp_path):
    root = tmp_path / "planar_sine"
    shutil.copytree(FIXTURE / "planar_sine", root)
    dataset = LeRobotDataset("local/planar_sine", root=root)
    states = np.asarray(dataset.hf_dataset.with_format("numpy")["observation.state"], dtype=np.float64)
    episodes = np.asarray(dataset.hf_dataset.with_format("numpy")["episode_index"])
    # lerobot-train: make_policy with the dataset's metadata fits it on every episode.
    config = LatentActionConfig(model="cvae", latent_dim=2, guard="end_effector", guard_robot="planar")
    policy = make_policy(config, ds_meta=dataset.meta)
    coverage = StateCoverage(states.astype(np.float32).astype(np.float64), episodes)
    assert policy.config.guard_states == len(states)
    assert policy.guard_runtime().familiarity.threshold == pytest.approx(coverage.threshold, rel=1e-9)
    # lerobot-latent-train: the same fit, on its training split.
    config = LatentActionConfig(model="cvae", latent_dim=2, guard="end_effector", guard_robot="planar")
    result = train_latent_policy(config, dataset, steps=2, batch_size=16, seed=0, progress=False)
    assert result.policy.config.guard_states == result.metrics["n_train"] < len(states)


def test_guard_settings_that_cannot_work_are_refused():
    with pytest.raises(ValueError, match="--policy.guard must be one of"):
        LatentActionConfig(guard="maybe")
    with pytest.raises(ValueError, match="guard_ramp_start"):
        LatentActionConfig(guard="end_effector", guard_ramp_start=1.0, guard_ramp_end=0.5)
    with pytest.raises(ValueError, match="guard_task"):
        LatentActionConfig(guard="return")


def test_the_env_info_carries_the_policys_alpha_and_trials_count_the_hand_overs(tmp_path):
    path, _ = guarded_checkpoint(tmp_path / "ckpt", "return")
    env = PlanarSineEnvConfig(operator_axes=2, guard=str(path)).make_env(with_operator=True)
    controller = LatentController.from_pretrained(path)
    observation, info = env.reset(seed=0)
    alphas = []
    for _ in range(40):
        command = controller.step(observation["latent"], observation["agent_pos"])
        assert info["guard_alpha"] == controller.guard_alpha  # the shadow's α is the policy's
        alphas.append(info["guard_alpha"])
        observation, _, _, _, info = env.step(command.astype(np.float32))
    assert alphas[0] < 0.5 <= alphas[-1]  # Sine starts off these data; the return fallback brings it back
    record = env.get_wrapper_attr("episodes")[-1]
    trial = measure(record, 0.05)
    owners = [in_control(a) for a in alphas]
    assert trial.fallback_share == pytest.approx(np.mean([o == "fallback" for o in owners]))
    assert trial.hand_overs == sum(a != b for a, b in zip(owners, owners[1:], strict=False))
    env.close()


def test_teleop_prints_each_hand_over(capsys):
    class Guarded:
        guard_alpha = np.array([1.0])

    policy, owner, printed = Guarded(), "latent", []
    for step, alpha in enumerate([1.0, 0.7, 0.45, 0.3, 0.45, 0.6, 1.0]):
        policy.guard_alpha = np.array([alpha])
        owner = announce_hand_over(policy, owner, step)
    printed = capsys.readouterr().out.splitlines()
    assert printed == [
        "step 2: the guard hands control to the fallback (α 0.45)",
        "step 5: the guard hands control to the latent (α 0.60)",
    ]
