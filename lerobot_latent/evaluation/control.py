"""Latent controllability (paper §III, §V): the smallest final-state error any bounded latent sequence
reaches, found by batched gradient-based shooting through the decoder and the known dynamics."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from lerobot_latent.runtime.decoder import EnsembleDecoder, LatentDecoder


def sample_pairs(
    episode_index: np.ndarray, num_pairs: int, min_gap: int, max_gap: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Random (start, goal) frame indices in the same episode, the goal `min_gap..max_gap` steps later.

    Raises:
        ValueError: if no episode is longer than `max_gap` frames.
    """
    episodes, starts, counts = np.unique(episode_index, return_index=True, return_counts=True)
    usable = counts > max_gap
    if not usable.any():
        raise ValueError(f"Controllability needs an episode longer than {max_gap} frames; none is.")
    starts, counts = starts[usable], counts[usable]
    chosen = rng.integers(len(starts), size=num_pairs)
    gap = rng.integers(min_gap, max_gap + 1, size=num_pairs)
    offset = (rng.random(num_pairs) * (counts[chosen] - gap)).astype(int)
    first = starts[chosen] + offset
    return first, first + gap


def shoot(
    decoder: LatentDecoder | EnsembleDecoder,
    starts: Tensor,
    goals: Tensor,
    horizons: np.ndarray | Tensor,
    error: Callable[[Tensor, Tensor], Tensor],
    dt: float,
    iterations: int = 100,
    lr: float = 0.3,
    seed: int = 0,
    init: Tensor | None = None,
) -> np.ndarray:
    """Minimum of `error(q_K, goal)` over latent sequences `z_1..z_K`, `|z| ≤ latent_range`, per pair.

    Pair `i` may act for `horizons[i]` steps (the robot holds still afterwards). Latents are parameterized
    as `latent_range·tanh(u)` and optimized with Adam on the squared error; the best error seen at any
    iteration is returned, so the result is an upper bound on each model's true minimum, found with the
    same budget for every model. `u` starts at `init` `(..., B, K, d)`, by default `0.1·N(0, 1)` drawn
    with `seed`. Leading dimensions of `starts`, `goals` and `horizons` (e.g. the members of an
    `EnsembleDecoder`) are kept: Adam acts per element, so each slice is searched independently.
    """
    horizons = torch.as_tensor(horizons).expand(starts.shape[:-1])
    k_max = int(horizons.max())
    if init is None:
        generator = torch.Generator().manual_seed(seed)
        init = 0.1 * torch.randn(*starts.shape[:-1], k_max, decoder.latent_dim, generator=generator)
    # Longest horizons first, so that at step k the pairs still acting are a prefix of the batch: the
    # decoder runs on that prefix only (each pair's search is independent, so the order is immaterial).
    order = torch.argsort(horizons, dim=-1, descending=True, stable=True)
    horizons = horizons.take_along_dim(order, dim=-1)
    starts, goals = (
        starts.take_along_dim(order[..., None], dim=-2),
        goals.take_along_dim(order[..., None], dim=-2),
    )
    init = init.take_along_dim(order[..., None, None], dim=-3)
    acting = [int((horizons > k).sum(dim=-1).max()) for k in range(k_max)]
    # dt where the pair still acts, else 0 (the robot holds still), per step.
    step_dt = (torch.arange(k_max) < horizons[..., None]).float()[..., None] * dt
    u = init[..., :k_max, :].clone().requires_grad_()
    optimizer = torch.optim.Adam([u], lr=lr)
    best = torch.full(starts.shape[:-1], torch.inf)
    for _ in range(iterations + 1):
        latents = decoder.latent_range * torch.tanh(u)
        q, finished = starts, []
        for k, n in enumerate(acting):
            if n < q.shape[-2]:
                finished.append(q[..., n:, :])
                q = q[..., :n, :]
            q = q + decoder(latents[..., :n, k, :], q) * step_dt[..., :n, k, :]
        errors = error(torch.cat([q, *reversed(finished)], dim=-2), goals)
        best = torch.minimum(best, errors.detach())
        optimizer.zero_grad()
        (errors**2).sum().backward()
        optimizer.step()
    return best.take_along_dim(torch.argsort(order, dim=-1), dim=-1).numpy()
