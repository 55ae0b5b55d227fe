"""Wall and CPU time of one `lerobot-latent-reproduce` job the old way (seeds trained one by one with
`train_latent_policy`, each controllability search alone through its `LatentDecoder`) against the new way
(the seeds trained as one batched ensemble, their searches as one batch through `FoldedDecoder`s), in the
same run and process.

The job is the reproduction's own (`pipeline.run_job`): train every seed, then run every measure on its
held-out test episodes, with the full run's settings (2,500 steps at batch 512, 1,000 control pairs) on
a freshly recorded dataset of `--num_pairs` pairs. The full run's jobs hold 10 seeds (`--seeds_per_job`).
One torch thread, as in the reproduction's workers.
The machine's load average is printed at the start and at the end: on a shared machine, compare the two
paths of one run, not runs.

    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_reproduce.py --task=planar_reach \
        --model=cvae --seeds=10
    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_reproduce.py --smoke    # as CI runs it

`--smoke` shrinks every size (seeds, pairs, steps and the evaluation) so that the run takes seconds: its
figures are not measurements.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import datasets  # noqa: E402
import torch  # noqa: E402

from lerobot_latent.evaluation.evaluate import EvalSettings  # noqa: E402
from lerobot_latent.evaluation.pipeline import Job, TrainSettings, record_task, run_job  # noqa: E402
from lerobot_latent.evaluation.tasks import TASKS  # noqa: E402
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS  # noqa: E402

#: The figures printed, the new way beside the old one (what the smoke test looks for in the output).
FIGURES = ("one by one (old)", "ensemble (new)")
#: What `--smoke` changes (flags given explicitly still win), and its evaluation.
SMOKE = {"seeds": 2, "num_pairs": 200, "steps": 20}
SMOKE_EVALUATION = EvalSettings(
    control_pairs=8,
    control_iterations=5,
    consistency_states=3,
    consistency_grid=5,
    disentanglement_states=3,
    reach_goals=3,
    reach_grid=5,
)


def timed(job: Job) -> tuple[float, float, list]:
    """Wall seconds, CPU seconds of this process and the measured values of `run_job(job)`."""
    wall, cpu = time.perf_counter(), time.process_time()
    measured = run_job(job)
    return time.perf_counter() - wall, time.process_time() - cpu, measured


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="planar_sine", choices=list(TASKS))
    parser.add_argument("--model", default="cvae", choices=[m for m in MODELS if m != "pca"])
    parser.add_argument("--seeds", type=int, default=10, help="seeds of the job")
    parser.add_argument("--num_pairs", type=int, default=10_000, help="pairs recorded for the dataset")
    parser.add_argument("--steps", type=int, default=2500, help="training steps")
    parser.add_argument(
        "--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}, a small evaluation"
    )
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()
    evaluation = SMOKE_EVALUATION if args.smoke else EvalSettings()
    torch.set_num_threads(1)
    datasets.disable_progress_bars()
    with tempfile.TemporaryDirectory(prefix="bench_reproduce_") as tmp:
        root = str(Path(tmp) / args.task)
        record_task(args.task, root, args.num_pairs)
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        base = Job(
            task=args.task,
            model=args.model,
            seeds=tuple(range(args.seeds)),
            dataset_root=root,
            train=TrainSettings(steps=args.steps),
            evaluation=evaluation,
        )
        unfolded = dataclasses.replace(evaluation, control_folded=False)
        one_by_one = dataclasses.replace(base, ensemble=False, evaluation=unfolded)
        old_wall, old_cpu, old = timed(one_by_one)
        new_wall, new_cpu, new = timed(base)
    print(f"{args.task} {args.model}, {args.seeds} seeds, {args.steps} steps:")
    print(f"  {FIGURES[0]}: {old_wall:7.1f} s wall, {old_cpu:7.1f} s CPU")
    print(
        f"  {FIGURES[1]}:   {new_wall:7.1f} s wall, {new_cpu:7.1f} s CPU ({old_wall / new_wall:.2f}x faster)"
    )
    for (_, _, seed, a), (_, _, _, b) in zip(old, new, strict=True):
        shown = ", ".join(f"{name} {a[name]:.3g}/{b[name]:.3g}" for name in ("test_mse", "control_error"))
        print(f"  seed {seed} old/new: {shown}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
