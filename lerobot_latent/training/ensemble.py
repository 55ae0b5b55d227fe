"""Training several seeds of one latent_action model at once, as one batched ensemble.

The policies are built and split exactly as by `train_latent_policy` (each seed its own initialization
and train/test episodes), their parameters and buffers are stacked (`torch.func.stack_module_state`) and
one Adam step updates all of them: `torch.func.vmap` runs the policy's own `loss_terms` for every member
on its own minibatch. Adam, the cosine schedule and the losses act per element, so each member follows
the same update rule as a separately trained policy; what the members share is the random stream their
minibatch indices, reparametrization noise and scaling factors α are drawn from (a member's draws are
independent of the other members'). An ensemble of one seed draws exactly what `train_latent_policy`
draws, so it reproduces it (to float32 rounding: batched products round differently). The tiny MLPs
cost per call rather than per row, so ten members train in about the time of three separate ones.
"""

from __future__ import annotations

import copy
import math
import time
import warnings

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch import Tensor
from torch.func import functional_call, stack_module_state, vmap
from tqdm import tqdm

from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.training.trainer import (
    TrainResult,
    build_optimizer,
    check_batch_size,
    prepare_training,
    train_latent_policy,
    training_result,
)


def fit_ensemble(
    policies: list[LatentActionPolicy],
    batches: list[dict[str, Tensor]],
    steps: int,
    batch_size: int,
    progress: bool = True,
) -> None:
    """Minimize each policy's loss on its own `batches[i]` with the optimizer and scheduler presets, all
    members in one vmapped step; the trained parameters and buffers are written back into `policies`."""
    if len(policies) != len(batches) or not policies:
        raise ValueError(f"fit_ensemble needs one batch per policy, got {len(policies)} and {len(batches)}.")
    config = policies[0].config
    for policy in policies:
        policy.train()
    params, buffers = stack_module_state(policies)
    template = copy.deepcopy(policies[0]).to("meta")
    optimizer = build_optimizer(config, list(params.values()))
    scheduler = config.get_scheduler_preset().build(optimizer, steps)
    keys = list(batches[0])
    sizes = [next(iter(batch.values())).shape[0] for batch in batches]

    # The private, parameterless copy whose call `functional_call` redirects to each member's tensors.
    template.forward = lambda batch: template.loss_terms(batch)["loss"]
    losses_of = vmap(
        lambda member_params, member_buffers, batch: functional_call(
            template, (member_params, member_buffers), args=(batch,)
        ),
        randomness="different",
    )
    bar = tqdm(range(steps), desc=f"train {config.model} ×{len(policies)}", unit="step", disable=not progress)
    with warnings.catch_warnings():
        # vmap loops over the members for the lerp_ of the running estimates (no batching rule): known.
        warnings.filterwarnings("ignore", message="There is a performance drop", category=UserWarning)
        for step in bar:
            indices = [torch.randint(n, (batch_size,)) for n in sizes]
            minibatch = {
                key: torch.stack([b[key][i] for b, i in zip(batches, indices, strict=True)]) for key in keys
            }
            losses = losses_of(params, buffers, minibatch)
            if not torch.isfinite(losses).all():
                bad = [i for i, loss in enumerate(losses.tolist()) if not math.isfinite(loss)]
                raise FloatingPointError(
                    f"The {config.model} loss of ensemble member(s) {bad} is not finite at step {step}; "
                    "nothing is saved. Lower --policy.optimizer_lr, or check the dataset for extreme values."
                )
            optimizer.zero_grad(set_to_none=True)
            losses.sum().backward()
            optimizer.step()
            scheduler.step()
            if step % 500 == 0 or step == steps - 1:
                bar.set_postfix(loss=f"{losses.mean().item():.4f}")
    with torch.no_grad():
        for i, policy in enumerate(policies):
            for name, tensor in [*policy.named_parameters(), *policy.named_buffers()]:
                tensor.copy_({**params, **buffers}[name][i])
            policy.eval()


def train_latent_ensemble(
    policy_cfg: LatentActionConfig,
    dataset: LeRobotDataset,
    seeds: list[int],
    steps: int = 15_000,
    batch_size: int = 256,
    test_fraction: float = 0.1,
    progress: bool = True,
) -> list[TrainResult]:
    """`train_latent_policy(policy_cfg, dataset, steps, batch_size, seed)` for every seed of `seeds`,
    trained as one ensemble (module docstring); PCA is fitted in closed form per seed as there."""
    if not seeds:
        raise ValueError("train_latent_ensemble needs at least one seed.")
    if policy_cfg.model == "pca":
        return [
            train_latent_policy(policy_cfg, dataset, steps, batch_size, seed, test_fraction, progress=False)
            for seed in seeds
        ]
    for name, on in (("relabel_copies", policy_cfg.relabel_copies), ("guard", policy_cfg.guard != "off")):
        if on:
            raise ValueError(
                f"--policy.{name} is not supported by the ensemble trainer; train each seed with "
                "train_latent_policy (lerobot-latent-train) instead."
            )
    runs = [prepare_training(copy.deepcopy(policy_cfg), dataset, seed, test_fraction) for seed in seeds]
    for run in runs:
        check_batch_size(run.policy.config, batch_size * len(runs), len(run.train_index))
    start = time.perf_counter()
    fit_ensemble([run.policy for run in runs], [run.train for run in runs], steps, batch_size, progress)
    for run in runs:
        run.policy.calibrate(run.train)
    train_time = (time.perf_counter() - start) / len(runs)
    return [training_result(run, steps, train_time) for run in runs]
