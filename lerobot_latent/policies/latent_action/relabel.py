"""Noisy-state relabeling: demonstrations with coverage off the demonstrated corridor (no I/O).

For each demonstrated state s, noisy copies s̃ = s + ε (ε ~ N(0, σ²) on the state entries that the
action's velocities integrate, e.g. joint positions) are labelled with the action that takes s̃ to the
demonstrated state j steps ahead (or behind) in j steps: a = (s_{t±j} − s̃) / (j·dt) on the velocity
entries, clipped to the action limits; every other action entry (a gripper button) is copied from the
demonstrated action. This is the recipe of the original authors' code (Losey et al., σ = 0.1 rad toward
states up to n steps ahead and behind) and of later latent-action work (LILA: σ = 0.01, windows of 1-10
steps; the repeated-interaction work: 5 copies per state, σ = 0.05, look-ahead 5).

Both trainers apply it through `LatentActionPolicy.forward` on batches whose `observation.state` holds
the demonstrated states at `look_ahead_offsets(...)` (shape `(B, K, D)`): `lerobot-train` gets them from
LeRobot's `delta_timestamps` (the policy's `observation_delta_indices`), `lerobot-latent-train` from
`episode_windows`, which clamps at the episode's ends exactly as `LeRobotDataset` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor


@dataclass(frozen=True)
class VelocitySemantics:
    """Which action entries are velocities of which state entries, and the step between frames.

    Attributes:
        velocity_of: Per action entry, the index of the state entry it is the time derivative of, or
            `None` for an entry copied from the demonstrated action.
        dt: Seconds between two frames (1 / the dataset's fps).
    """

    velocity_of: tuple[int | None, ...]
    dt: float

    def __post_init__(self) -> None:
        targets = [i for i in self.velocity_of if i is not None]
        if not targets:
            raise ValueError(f"velocity_of {self.velocity_of} names no velocity entry; nothing to relabel.")
        if len(set(targets)) != len(targets) or min(targets) < 0:
            raise ValueError(f"velocity_of {self.velocity_of} must name distinct non-negative state entries.")
        if not self.dt > 0:
            raise ValueError(f"The time step dt must be positive, got {self.dt}.")

    @property
    def action_entries(self) -> list[int]:
        """The action entries that are velocities."""
        return [k for k, i in enumerate(self.velocity_of) if i is not None]

    @property
    def state_entries(self) -> list[int]:
        """The state entries those velocities integrate (the noisy ones), in the same order."""
        return [i for i in self.velocity_of if i is not None]


def look_ahead_offsets(horizon: int, behind: bool) -> list[int]:
    """Frame offsets of the window a relabeling batch holds: 0..horizon, or −horizon..horizon."""
    if horizon < 1:
        raise ValueError(f"The relabeling horizon must be at least 1 step, got {horizon}.")
    return list(range(-horizon if behind else 0, horizon + 1))


def episode_windows(values: Tensor, episode_index: np.ndarray, offsets: list[int]) -> Tensor:
    """`(N, K, D)`: for each frame the rows at `offsets` from it, clamped into its own episode (as
    LeRobot's `delta_timestamps` query them). Episodes must be contiguous runs of frames."""
    episode_index = np.asarray(episode_index)
    starts = np.flatnonzero(np.r_[True, episode_index[1:] != episode_index[:-1]])
    if len(starts) != len(np.unique(episode_index)):
        raise ValueError("episode_windows needs each episode's frames in one contiguous run.")
    ends = np.r_[starts[1:], len(episode_index)]
    lengths = ends - starts
    first = np.repeat(starts, lengths)
    last = np.repeat(ends - 1, lengths)
    rows = np.arange(len(episode_index))[:, None] + np.asarray(offsets)[None, :]
    rows = np.clip(rows, first[:, None], last[:, None])
    return values[torch.as_tensor(rows)]


def relabel(
    window: Tensor,
    offsets: list[int],
    action: Tensor,
    semantics: VelocitySemantics,
    copies: int,
    sigma: float,
    low: Tensor,
    high: Tensor,
) -> tuple[Tensor, Tensor, Tensor]:
    """Noisy copies of the demonstrated states and their labels, in state and action units.

    Args:
        window: `(B, K, D)` demonstrated states at `offsets` (one of them 0: the state itself).
        offsets: The K frame offsets of `window`; each copy's target is one non-zero offset, uniformly.
        action: `(B, A)` demonstrated actions (their non-velocity entries are copied).
        semantics: Which action entries are velocities of which state entries, and dt.
        copies: Noisy copies per state.
        sigma: Standard deviation of the state noise (state units, e.g. rad).
        low, high: `(A,)` action limits the labels are clipped to.

    Returns:
        The noisy states `(copies·B, D)`, their labels `(copies·B, A)` and, per copy, the row of the batch
        it was made from `(copies·B,)` (copy c of row b at c·B + b). Draws from torch's global generator.
    """
    rows, _, _ = window.shape
    current = window[:, offsets.index(0)]
    targets = [k for k, offset in enumerate(offsets) if offset != 0]
    state_entries, action_entries = semantics.state_entries, semantics.action_entries
    noise = torch.randn(copies, rows, len(state_entries), dtype=window.dtype, device=window.device) * sigma
    pick = torch.randint(len(targets), (copies, rows), device=window.device)
    choice = torch.as_tensor(targets, device=window.device)[pick]
    steps = torch.as_tensor(offsets, dtype=window.dtype, device=window.device).abs()[choice]
    source = torch.arange(rows, device=window.device).repeat(copies)
    noisy = current.repeat(copies, 1)
    noisy[:, state_entries] = noisy[:, state_entries] + noise.reshape(-1, len(state_entries))
    goal = window[source, choice.reshape(-1)][:, state_entries]
    labels = action.repeat(copies, 1)
    velocity = (goal - noisy[:, state_entries]) / (steps.reshape(-1, 1) * semantics.dt)
    labels[:, action_entries] = torch.minimum(
        torch.maximum(velocity, low[action_entries]), high[action_entries]
    )
    return noisy, labels, source
