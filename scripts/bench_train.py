"""Benchmark the fast trainer against `lerobot-train` on the 10k-pair Sine dataset.

1. Trains a cVAE for 5k, 10k and 15k steps (`lerobot-latent-train`'s default) and reports wall time and
   test MSE of each, next to a 30k-step run (the converged reference).
2. Measures steps/s of the fast trainer and of `lerobot-train` at the same batch size, in the same run
   (lerobot-train is timed at two step counts, so its start-up cost cancels out).

    python scripts/bench_train.py [--dataset_root=DIR] [--batch_size=64]
    python scripts/bench_train.py --smoke    # tiny sizes (seconds), as CI runs it: not a measurement
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig
from lerobot_latent.training.trainer import train_latent_policy

REPO_ID = "local/planar_sine"
#: The figures printed beside their baselines (the reference run, lerobot-train) (what the smoke test looks
#: for in the output).
FIGURES = ("(reference)", "lerobot-latent-train", "lerobot-train")
#: What `--smoke` changes (flags given explicitly still win).
SMOKE = {
    "num_episodes": 4,
    "budgets": [10, 20],
    "reference_steps": 40,
    "fast_steps": 20,
    "lerobot_steps": [2, 4],
}


def lerobot_train_seconds(root: Path, steps: int, batch_size: int, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run(
        [
            str(Path(sys.executable).parent / "lerobot-train"),
            "--policy.type=latent_action",
            "--policy.model=cvae",
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={root}",
            "--policy.device=cpu",
            f"--steps={steps}",
            f"--batch_size={batch_size}",
            f"--save_freq={steps}",
            f"--output_dir={out}",
        ],
        check=True,
        capture_output=True,
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--dataset_root", type=Path, help="a recorded planar_sine dataset (default: record one)"
    )
    parser.add_argument("--batch_size", type=int, default=64, help="batch size of the steps/s comparison")
    parser.add_argument("--num_episodes", type=int, help="episodes recorded (default: the task's 100)")
    parser.add_argument(
        "--budgets", type=int, nargs="+", default=[5_000, 10_000, 15_000], help="training budgets compared"
    )
    parser.add_argument("--reference_steps", type=int, default=30_000, help="steps of the converged run")
    parser.add_argument("--fast_steps", type=int, default=3000, help="steps timed of the fast trainer")
    parser.add_argument(
        "--lerobot_steps", type=int, nargs=2, default=[100, 400], help="the two lerobot-train step counts"
    )
    parser.add_argument("--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}")
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="bench_train_") as tmp:
        bench(args, Path(tmp))


def bench(args: argparse.Namespace, tmp: Path) -> None:
    """Both benchmarks (module docstring), with scratch files under `tmp`."""
    root = args.dataset_root
    if root is None:
        root = tmp / "planar_sine"
        data = DatasetRecordConfig(REPO_ID, str(root), num_episodes=args.num_episodes)
        record_dataset(RecordConfig(env=PlanarSineEnvConfig(), dataset=data))
    dataset = LeRobotDataset(REPO_ID, root=root)
    print(f"dataset: {dataset.num_frames} state-action pairs, {dataset.num_episodes} episodes")

    pca = train_latent_policy(LatentActionConfig(model="pca"), dataset, progress=False).metrics["test_mse"]
    reference = train_latent_policy(
        LatentActionConfig(model="cvae"), dataset, steps=args.reference_steps, progress=False
    )
    ref = reference.metrics
    print(f"cVAE test MSE by training budget (batch 256; converged reference: {ref['test_mse']:.3e}):")
    for steps in args.budgets:
        m = train_latent_policy(
            LatentActionConfig(model="cvae"), dataset, steps=steps, progress=False
        ).metrics
        print(
            f"  {steps:6d} steps  {m['train_time_s']:5.1f} s  test MSE {m['test_mse']:.3e} "
            f"({m['test_mse'] / pca:.2%} of PCA, {m['test_mse'] / ref['test_mse'] - 1:+.1%} vs reference)"
        )
    print(f"  {ref['steps']:6d} steps  {ref['train_time_s']:5.1f} s  {FIGURES[0]}")

    fast_steps = args.fast_steps
    fast = train_latent_policy(
        LatentActionConfig(model="cvae"),
        dataset,
        steps=fast_steps,
        batch_size=args.batch_size,
        progress=False,
    ).metrics
    fast_rate = fast_steps / fast["train_time_s"]
    short, long = args.lerobot_steps
    t_short = lerobot_train_seconds(root, short, args.batch_size, tmp / "lt_short")
    t_long = lerobot_train_seconds(root, long, args.batch_size, tmp / "lt_long")
    lerobot_rate = (long - short) / (t_long - t_short)
    print(f"steps/s at batch size {args.batch_size}:")
    print(f"  {FIGURES[1]}  {fast_rate:8.0f}")
    print(f"  {FIGURES[2]}         {lerobot_rate:8.0f}   (speed-up {fast_rate / lerobot_rate:.1f}x)")


if __name__ == "__main__":
    main()
