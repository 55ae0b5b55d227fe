"""Benchmark the real-time decode path on one CPU thread.

Prints p50/p99 latency of `LatentController.step` next to, from the same run, an eager-torch loop like
the original authors' (tensor from NumPy, cat, decoder, back to NumPy) and LeRobot's
preprocessor → `select_action` → postprocessor pipeline (batch 1), each for the previous code (the
reference commit, `reference_code.py`) and the current code, in alternating rounds of one run (the
medians over the rounds), with the targets: `LatentController.step` p50 ≤ 12 µs and p99 ≤ 30 µs, the
LeRobot pipeline p50 ≤ 250 µs.

    python scripts/bench_control.py [--checkpoint=PATH] [--calls=20000] [--rounds=5] [--reference=COMMIT|none]
"""

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors
from reference_code import REFERENCE_COMMIT, Versions

from lerobot_latent import LatentController
from lerobot_latent.checkpoints.latent_checkpoint import load_checkpoint
from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy

#: Each path's targets (p50, p99) in µs; None: no target.
TARGETS = {
    "LatentController.step (ours)": (12.0, 30.0),
    "eager torch decoder loop (baseline)": (None, None),
    "LeRobot pre → select_action → post": (250.0, None),
}


def paper_size_checkpoint(directory: str) -> str:
    """A cVAE with the paper's decoder size (3 linear layers of width 30) for a 5-joint arm."""
    config = LatentActionConfig(
        model="cvae",
        input_features={"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(5,))},
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
    )
    policy = LatentActionPolicy(config)
    ones = torch.ones(5)
    stats = {
        "observation.state": {"mean": 0.1 * ones, "std": ones},
        "action": {"mean": 0.0 * ones, "std": 0.2 * ones, "min": -ones, "max": ones},
    }
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    for item in (policy, pre, post):
        item.save_pretrained(directory)
    return directory


def latencies_us(fn: Callable[[], object], calls: int) -> np.ndarray:
    for _ in range(min(1000, calls)):
        fn()
    out = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        start = clock()
        fn()
        out[i] = clock() - start
    return out / 1000.0


_paths: dict[str, tuple[Callable[[], object], int]] = {}


def setup(checkpoint_path: str, calls: int) -> str:
    """Load the checkpoint and build the three timed paths (in this process); returns the decoder."""
    torch.set_num_threads(1)
    checkpoint = load_checkpoint(checkpoint_path)
    controller = LatentController.from_checkpoint(checkpoint)
    policy, config = checkpoint.policy, checkpoint.policy.config
    rng = np.random.default_rng(0)
    q = rng.normal(size=config.condition_dim)
    z = np.full(config.latent_dim, 0.5)

    decoder = policy.model.decoder

    def eager_torch() -> np.ndarray:
        with torch.no_grad():
            x = torch.cat((torch.FloatTensor(z), torch.FloatTensor(q)), 0)
            return decoder(x).numpy()

    def lerobot_pipeline() -> torch.Tensor:
        batch = checkpoint.preprocessor(
            {
                "observation.state": torch.from_numpy(q).float(),
                "observation.latent": torch.from_numpy(z).float(),
            }
        )
        return checkpoint.postprocessor(policy.select_action(batch))

    _paths.update(
        {
            "LatentController.step (ours)": (lambda: controller.step(z, q), calls),
            "eager torch decoder loop (baseline)": (eager_torch, calls),
            "LeRobot pre → select_action → post": (lerobot_pipeline, max(calls // 10, 100)),
        }
    )
    return f"{config.model}, {config.num_layers} linear layers of width {config.hidden_dim}, 1 thread"


def percentiles(name: str) -> tuple[float, float]:
    """p50 and p99 (µs) of one round of `name`'s calls."""
    fn, calls = _paths[name]
    values = latencies_us(fn, calls)
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--checkpoint", help="latent_action pretrained_model folder (default: paper-size cVAE)"
    )
    parser.add_argument("--calls", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds per version")
    parser.add_argument(
        "--reference", default=REFERENCE_COMMIT, help="commit of the previous code ('none': skip it)"
    )
    args = parser.parse_args()
    reference = None if args.reference == "none" else args.reference

    with tempfile.TemporaryDirectory() as tmp, Versions("bench_control", reference) as versions:
        path = args.checkpoint or paper_size_checkpoint(tmp)
        described = versions.call_all("setup", path, args.calls)["current"]
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        rows = {name: versions.interleaved("percentiles", name, rounds=args.rounds) for name in TARGETS}
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print(f"decoder: {described}; medians over {args.rounds} alternating rounds per version")
    if reference:
        print(f"previous code: commit {reference}")
    labels = list(next(iter(rows.values())))
    header = "".join(f" {label + ' p50':>13s} {label + ' p99':>13s}" for label in labels)
    print(f"{'path µs':38s}{header}   target p50 / p99")
    for name, results in rows.items():
        cells = "".join(
            f" {np.median([r[i] for r in results[label]]):13.1f}" for label in labels for i in (0, 1)
        )
        target = " / ".join("-" if t is None else f"≤ {t:g}" for t in TARGETS[name])
        print(f"{name:38s}{cells}   {target}")


if __name__ == "__main__":
    main()
