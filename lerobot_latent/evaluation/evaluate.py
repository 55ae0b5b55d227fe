"""Measuring one trained embedding on its task: accuracy, controllability, consistency/scalability,
disentanglement and reach (the paper's §V dependent measures)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from lerobot_latent.evaluation import metrics
from lerobot_latent.evaluation.control import sample_pairs, shoot
from lerobot_latent.evaluation.joystick import proportionality
from lerobot_latent.evaluation.tasks import EvalTask
from lerobot_latent.runtime.decoder import (
    EnsembleDecoder,
    FoldedDecoder,
    LatentDecoder,
    end_effector,
    rollout,
)
from lerobot_latent.tasks.planar import kinematics
from lerobot_latent.tasks.planar.reach import START_POSTURE


@dataclass
class EvalSettings:
    """How much evaluation each model gets (the same for every model).

    Args:
        control_pairs: (start, goal) pairs of the controllability search.
        control_min_gap: Fewest demonstration steps between start and goal.
        control_max_gap: Most demonstration steps between start and goal; a pair may act for twice its gap.
        control_iterations: Adam iterations of the latent search.
        control_lr: Adam learning rate of the latent search.
        control_folded: Search through `FoldedDecoder`s (False: through the `LatentDecoder`s themselves,
            the same search up to floating-point rounding, slower; for benchmarks).
        consistency_states: States along the task at which the latent grid is applied.
        consistency_grid: Latent values in `[-1, 1]` applied at each state.
        disentanglement_states: States at which the latent axes' end-effector motions are compared.
        reach_goals: Goals sampled from the reach task's goal region.
        reach_grid: Constant latents tried for each goal.
    """

    control_pairs: int = 1000
    control_min_gap: int = 5
    control_max_gap: int = 20
    control_iterations: int = 100
    control_lr: float = 0.3
    control_folded: bool = True
    consistency_states: int = 25
    consistency_grid: int = 21
    disentanglement_states: int = 25
    reach_goals: int = 100
    reach_grid: int = 41


def one_step(decoder: LatentDecoder, latent: np.ndarray, state: np.ndarray, dt: float) -> np.ndarray:
    """The states `q + φ(z, q)·dt` after one transition, for batches of latents and states."""
    with torch.no_grad():
        q = torch.as_tensor(state, dtype=torch.float32)
        action = decoder(torch.as_tensor(latent, dtype=torch.float32), q)
    return (q + action * dt).double().numpy()


def controllability(
    task: EvalTask,
    env,
    decoder: LatentDecoder,
    test_states: Tensor,
    test_episodes: np.ndarray,
    s: EvalSettings,
) -> float:
    """Mean minimum final error between test-set (start, goal) pairs of the same episode."""
    return ensemble_controllability(task, env, [decoder], [test_states], [test_episodes], s)[0]


def ensemble_controllability(
    task: EvalTask,
    env,
    decoders: list[LatentDecoder],
    test_states: list[Tensor],
    test_episodes: list[np.ndarray],
    s: EvalSettings,
) -> list[float]:
    """`controllability` of each decoder on its own test set, searched for all of them at once.

    Each member gets the pairs and the initial latents it gets alone (the same random draws), so its
    result is that of `controllability` up to floating-point rounding of the batched decoder. The search
    runs through `FoldedDecoder`s (unless `s.control_folded` is off): the same functions in half the
    tensor operations.
    """
    starts, goals, horizons, inits = [], [], [], []
    for states, episodes in zip(test_states, test_episodes, strict=True):
        rng = np.random.default_rng(0)
        first, last = sample_pairs(episodes, s.control_pairs, s.control_min_gap, s.control_max_gap, rng)
        starts.append(states[first])
        goals.append(states[last])
        horizons.append(torch.as_tensor(2 * (last - first)))
        k_max = int(horizons[-1].max())
        generator = torch.Generator().manual_seed(0)
        inits.append(0.1 * torch.randn(s.control_pairs, k_max, decoders[0].latent_dim, generator=generator))
    k_max = max(init.shape[1] for init in inits)
    inits = [nn.functional.pad(init, (0, 0, 0, k_max - init.shape[1])) for init in inits]
    single = len(decoders) == 1  # one decoder alone, unbatched (exactly the search of one model)

    def batched(values: list[Tensor]) -> Tensor:
        return values[0] if single else torch.stack(values)

    folded = [FoldedDecoder(decoder) for decoder in decoders] if s.control_folded else decoders
    errors = shoot(
        folded[0] if single else EnsembleDecoder(folded),
        batched(starts),
        batched(goals),
        horizons=batched(horizons),
        error=lambda q, goal: task.control_error(env, q, goal),
        dt=env.dt,
        iterations=s.control_iterations,
        lr=s.control_lr,
        init=batched(inits),
    )
    return [float(member.mean()) for member in errors.reshape(len(decoders), -1)]


def consistency_states(task: EvalTask, env, test_states: np.ndarray, s: EvalSettings) -> np.ndarray:
    """`s.consistency_states` test states spread evenly along the task axis."""
    order = np.argsort(task.coordinate(env, test_states))
    return test_states[order[np.linspace(0, len(order) - 1, s.consistency_states).round().astype(int)]]


def consistency_r2(
    task: EvalTask, env, decoder: LatentDecoder, test_states: np.ndarray, s: EvalSettings
) -> float:
    """R² of the line from z to the signed distance moved along the task axis, pooled over states."""
    picks = consistency_states(task, env, test_states, s)
    grid = np.linspace(-1.0, 1.0, s.consistency_grid)
    states = np.repeat(picks, len(grid), axis=0)
    latents = np.tile(grid, len(picks))[:, None]
    progress = task.progress(env, states, one_step(decoder, latents, states, env.dt))
    return metrics.linear_fit_r2(latents[:, 0], progress)


def disentanglement_deg(env, decoder: LatentDecoder, test_states: np.ndarray, s: EvalSettings) -> float:
    """Mean angle between the end-effector motions of z₁ and z₂ (central differences at ±1)."""
    rng = np.random.default_rng(0)
    states = test_states[rng.choice(len(test_states), s.disentanglement_states, replace=False)]
    directions = []
    for axis in range(2):
        unit = np.zeros((len(states), 2))
        unit[:, axis] = 1.0
        forward = kinematics.end_effector(one_step(decoder, unit, states, env.dt), env.link_length)
        backward = kinematics.end_effector(one_step(decoder, -unit, states, env.dt), env.link_length)
        directions.append(forward - backward)
    return float(metrics.line_angle_deg(*directions).mean())


def reach_rollouts(env, decoder: LatentDecoder, grid: np.ndarray, steps: int) -> np.ndarray:
    """End-effector paths from the start posture under each constant latent of `grid`: `(G, steps+1, 2)`."""
    start = torch.as_tensor(START_POSTURE, dtype=torch.float32).expand(len(grid), -1)
    latents = torch.as_tensor(grid, dtype=torch.float32)[:, None, None].expand(-1, steps, 1)
    with torch.no_grad():
        states = rollout(decoder, start, latents, env.dt)
    return end_effector(states.double(), env.link_length).numpy()


def reach(env, decoder: LatentDecoder, episode_length: int, s: EvalSettings) -> dict[str, float]:
    """The paper's reach test: mean final distance to sampled goals and path length, holding the best
    constant z of the grid for each goal (`reach_final_dist`, `reach_path_length`).

    Also, as a clearly separate variant, the same with only full deflection held (z = -1 or +1, whichever
    ends closer): `reach_full_final_dist`, `reach_full_path_length`. For a latent that means "how fast,
    towards which side" this is the constant input an operator would hold; it is never better than the
    paper's measure, whose grid includes ±1.
    """
    grid = np.linspace(-1.0, 1.0, s.reach_grid)
    paths = reach_rollouts(env, decoder, grid, episode_length)
    goals = env.region.sample(np.random.default_rng(0), s.reach_goals)
    distances = np.linalg.norm(paths[None, :, -1] - goals[:, None], axis=-1)
    results = {}
    for name, columns in (("reach", np.arange(len(grid))), ("reach_full", np.array([0, len(grid) - 1]))):
        best = columns[distances[:, columns].argmin(axis=1)]
        results[f"{name}_final_dist"] = float(distances[np.arange(len(goals)), best].mean())
        results[f"{name}_path_length"] = float(metrics.path_length(paths[best]).mean())
    return results


def evaluate_model(
    task: EvalTask,
    env,
    decoder: LatentDecoder,
    test_states: np.ndarray,
    test_episodes: np.ndarray,
    episode_length: int,
    settings: EvalSettings,
    control_error: float | None = None,
) -> dict[str, float]:
    """Every metric that applies to `task`, in absolute units (relative ones are formed across models).

    `control_error`: the controllability if already measured (e.g. by `ensemble_controllability`).
    """
    if control_error is None:
        states = torch.as_tensor(test_states, dtype=torch.float32)
        control_error = controllability(task, env, decoder, states, test_episodes, settings)
    results = {"control_error": control_error}
    if task.progress is not None:
        results["r2"] = consistency_r2(task, env, decoder, test_states, settings)
        results.update(
            proportionality(
                decoder,
                consistency_states(task, env, test_states, settings),
                lambda q, z: task.progress(env, q, one_step(decoder, z, q, env.dt)),
                settings.consistency_grid,
            )
        )
    if task.disentanglement:
        results["latent_angle_deg"] = disentanglement_deg(env, decoder, test_states, settings)
    if task.reach:
        results.update(reach(env, decoder, episode_length, settings))
    return results
