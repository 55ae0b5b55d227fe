"""Noisy-state relabeling: labels lead back onto the demonstration, refusals, and both trainers agree."""

import numpy as np
import pytest
import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.policies.latent_action.relabel import (
    VelocitySemantics,
    episode_windows,
    look_ahead_offsets,
    relabel,
)
from lerobot_latent.training.trainer import prepare_training


def straight_line(frames: int, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
    """A 3-joint demonstration moving at constant velocity, with a fourth (gripper) state entry."""
    velocity = torch.tensor([0.2, -0.1, 0.05])
    t = torch.arange(frames, dtype=torch.float32)[:, None] * dt
    joints = torch.tensor([0.1, 0.4, -0.3]) + t * velocity
    state = torch.cat([joints, torch.full((frames, 1), 0.04)], dim=1)
    action = torch.cat([velocity.expand(frames, 3), torch.ones(frames, 1)], dim=1)
    return state, action


@pytest.mark.parametrize("behind", [False, True])
def test_labels_of_a_straight_line_lead_back_onto_it(behind):
    dt, horizon, copies = 0.05, 4, 6
    state, action = straight_line(40, dt)
    offsets = look_ahead_offsets(horizon, behind)
    window = episode_windows(state, np.zeros(len(state)), offsets)
    semantics = VelocitySemantics(velocity_of=(0, 1, 2, None), dt=dt)
    wide = torch.full((4,), 100.0)
    torch.manual_seed(0)
    noisy, labels, source = relabel(window, offsets, action, semantics, copies, 0.1, -wide, wide)
    assert noisy.shape == (copies * 40, 4) and labels.shape == (copies * 40, 4)
    assert not torch.allclose(noisy[:, :3], state[source, :3])  # the joints are perturbed ...
    assert torch.equal(noisy[:, 3], state[source, 3])  # ... the gripper opening is not
    assert torch.equal(labels[:, 3], action[source, 3])  # the gripper button is copied
    # Following the label for j steps lands on the demonstrated state j steps ahead (or behind).
    landed = torch.stack([noisy[:, :3] + labels[:, :3] * abs(j) * dt for j in offsets if j], dim=1)
    targets = torch.stack([window[source, k, :3] for k, j in enumerate(offsets) if j], dim=1)
    error = (landed - targets).norm(dim=-1).min(dim=1).values
    assert error.max() < 1e-5
    # And that point lies on the demonstrated line.
    best = landed[torch.arange(len(landed)), (landed - targets).norm(dim=-1).argmin(dim=1)]
    direction = action[0, :3] / action[0, :3].norm()
    along = ((best - state[0, :3]) @ direction)[:, None] * direction
    assert (best - state[0, :3] - along).norm(dim=-1).max() < 1e-5


def test_labels_are_clipped_to_the_action_limits():
    state, action = straight_line(20, 0.05)
    offsets = look_ahead_offsets(1, False)
    window = episode_windows(state, np.zeros(20), offsets)
    limit = torch.full((4,), 0.3)
    torch.manual_seed(1)
    _, labels, _ = relabel(
        window, offsets, action, VelocitySemantics((0, 1, 2, None), 0.05), 4, 0.1, -limit, limit
    )
    assert labels[:, :3].abs().max() <= 0.3 and (labels[:, :3].abs() == 0.3).any()


def test_episode_windows_stay_inside_each_episode():
    values = torch.arange(7, dtype=torch.float32)[:, None]
    windows = episode_windows(values, np.array([0, 0, 0, 1, 1, 1, 1]), [-1, 0, 2])
    assert windows[:, :, 0].tolist() == [
        [0, 0, 2],
        [0, 1, 2],
        [1, 2, 2],
        [3, 3, 5],
        [3, 4, 6],
        [4, 5, 6],
        [5, 6, 6],
    ]


def test_relabeling_needs_a_task_with_velocity_semantics(sine_dataset):
    with pytest.raises(ValueError, match="--policy.relabel_task"):
        LatentActionConfig(relabel_copies=2)
    config = LatentActionConfig(relabel_copies=2, relabel_task="pusht")  # LeRobot's task declares none
    with pytest.raises(ValueError, match="relabel_copies: task pusht declares no velocity semantics"):
        make_policy(config, ds_meta=sine_dataset.meta)
    with pytest.raises(ValueError, match="declares velocities"):  # Feed's 8 entries, not Sine's 5
        make_policy(
            LatentActionConfig(relabel_copies=2, relabel_task="robosuite_feed"), ds_meta=sine_dataset.meta
        )


def test_both_trainers_see_the_same_batches_and_loss(sine_dataset):
    config = LatentActionConfig(
        model="cvae", relabel_copies=3, relabel_horizon=3, relabel_behind=True, relabel_task="planar_sine"
    )
    run = prepare_training(config, sine_dataset, seed=0)
    # lerobot-train: LeRobot's dataset with the policy's delta_timestamps, its DataLoader and preprocessor.
    lerobot_policy = make_policy(LatentActionConfig(**vars(config)), ds_meta=sine_dataset.meta)
    for name in ("relabel_state_affine", "relabel_action_affine", "relabel_limits"):
        assert torch.allclose(getattr(lerobot_policy, name), getattr(run.policy, name))
    windowed = LeRobotDataset(
        sine_dataset.repo_id,
        root=sine_dataset.root,
        delta_timestamps=resolve_delta_timestamps(config, sine_dataset.meta),
    )
    positions = [0, 1, 50, 99, 100, 101, 600]  # episode starts and ends (100 frames each) among them
    frames = run.train_index[positions]
    batch = torch.utils.data.default_collate([windowed[int(i)] for i in frames])
    batch = run.preprocessor(batch)
    assert batch[OBS_STATE].shape == (len(frames), 7, 5)
    ours = {key: value[positions] for key, value in run.fit_batch.items()}
    assert torch.allclose(batch[OBS_STATE], ours[OBS_STATE], atol=1e-6)
    assert torch.allclose(batch[ACTION], ours[ACTION], atol=1e-6)
    run.policy.train()
    torch.manual_seed(7)
    loss_lerobot, _ = run.policy.forward(batch)
    torch.manual_seed(7)
    loss_ours, _ = run.policy.forward(ours)
    assert torch.allclose(loss_lerobot, loss_ours, atol=1e-6)
    torch.manual_seed(7)
    rows = run.policy.training_batch(ours)
    assert rows[ACTION].shape == (4 * len(frames), 5)  # the batch and 3 relabeled copies of each row
    assert not torch.allclose(rows[OBS_STATE][len(frames) :], ours[OBS_STATE][:, 3].repeat(3, 1))
