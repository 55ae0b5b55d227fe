"""CPU time of one ensemble training step of the latent_action networks, the new way against the plain
way, in the same run and process (rounds alternate; medians over rounds).

- new: `TanhMLP` (tanh evaluated through σ, rows as the columns of the products) and Adam's fused kernel
  (`training.trainer.build_optimizer`), as `lerobot-latent-reproduce` trains;
- plain: the same parameters through `nn.Sequential`'s own forward (tanh, row-major products) and
  LeRobot's preset Adam (`AdamConfig.build`), as before.

Sizes are the reproduction's: 5 members, batch 512, hidden 30, 3 layers, the Sine task's 5-joint state
and action, one torch thread. Training data are random (the cost of a step does not depend on them).
On a machine whose speed drifts, compare the two columns of one run, not runs.

    .venv/bin/python scripts/bench_layers.py [--model=cvae] [--rounds=9] [--steps=200]
    .venv/bin/python scripts/bench_layers.py --smoke    # tiny sizes (seconds), as CI runs it
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import time

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import nn

from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS
from lerobot_latent.policies.latent_action.modeling_latent_action import TanhMLP
from lerobot_latent.training import ensemble

MEMBERS, ROWS, BATCH, JOINTS = 5, 9000, 512, 5
#: The new way, as imported (the plain way replaces both while it is timed).
NEW_FORWARD, NEW_OPTIMIZER = TanhMLP.forward, ensemble.build_optimizer
#: The figures printed, the new way beside the plain way (what the smoke test looks for in the output).
FIGURES = ("CPU ms per training step",)
#: What `--smoke` changes (flags given explicitly still win): both orders of the alternation, 3 steps.
SMOKE = {"rounds": 2, "steps": 3}


def ms_per_step(policies: list[LatentActionPolicy], batches: list[dict], steps: int, new: bool) -> float:
    """CPU milliseconds per `fit_ensemble` step, the new way or the plain way (module docstring)."""
    TanhMLP.forward = NEW_FORWARD if new else nn.Sequential.forward
    ensemble.build_optimizer = NEW_OPTIMIZER if new else plain_optimizer
    members = [copy.deepcopy(policy) for policy in policies]
    start = time.process_time()
    ensemble.fit_ensemble(members, batches, steps, BATCH, progress=False)
    return (time.process_time() - start) / steps * 1e3


def plain_optimizer(config: LatentActionConfig, params) -> torch.optim.Optimizer:
    """LeRobot's preset Adam, as `AdamConfig.build` makes it (not fused)."""
    return config.get_optimizer_preset().build(params)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--model", choices=[m for m in MODELS if m != "pca"], default="cvae")
    parser.add_argument("--rounds", type=int, default=9, help="alternating rounds of both ways")
    parser.add_argument("--steps", type=int, default=200, help="training steps per round and way")
    parser.add_argument("--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}")
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()
    for name in ("rounds", "steps"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}.")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    feature = PolicyFeature(type=FeatureType.STATE, shape=(JOINTS,))
    config = LatentActionConfig(
        model=args.model,
        input_features={OBS_STATE: feature},
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(JOINTS,))},
    )
    policies = [LatentActionPolicy(copy.deepcopy(config)) for _ in range(MEMBERS)]
    batches = [{OBS_STATE: torch.randn(ROWS, JOINTS), ACTION: torch.randn(ROWS, JOINTS)} for _ in policies]
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    times: dict[bool, list[float]] = {True: [], False: []}
    for round_ in range(args.rounds):
        for new in (True, False) if round_ % 2 == 0 else (False, True):
            times[new].append(ms_per_step(policies, batches, args.steps, new))
    new, plain = statistics.median(times[True]), statistics.median(times[False])
    print(
        f"{args.model} ×{MEMBERS}, batch {BATCH}: {FIGURES[0]}, median of {args.rounds} rounds "
        f"(range): new {new:.2f} ({min(times[True]):.2f}–{max(times[True]):.2f}), plain {plain:.2f} "
        f"({min(times[False]):.2f}–{max(times[False]):.2f}); new/plain {new / plain:.2f}"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
