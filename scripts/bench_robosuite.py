"""Benchmarks of the robosuite tasks: env.step throughput against robosuite's Lift under the same
controller, recording throughput against raw env.step, and the speed-up of `--num_workers=2`.

The recording's share of raw env.step is printed per wall-clock second and per second of this process'
CPU time; on a machine shared with other jobs the second is the one to compare across runs. Grasp is
measured per object (env.step, and a recording against its raw env.step).

    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_robosuite.py
    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_robosuite.py --cook --steps=300
    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_robosuite.py --smoke    # as CI runs it

`--smoke` runs the default benchmarks (not `--cook`) at tiny sizes, in seconds: its figures are not
measurements.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import robosuite  # noqa: E402
from tqdm import tqdm  # noqa: E402

import robosuite_tasks  # noqa: E402, F401  (registers Feed, Pour and Grasp)
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.tasks.robosuite import (  # noqa: E402
    GRASP_VARIANTS,
    RobosuiteCookConfig,
    RobosuiteFeedConfig,
    RobosuiteGraspConfig,
)
from robosuite_tasks.assistive_env import joint_velocity_controller_config  # noqa: E402

#: The figures printed beside their baselines (Lift, raw env.step, 1 worker) (what the smoke test looks
#: for in the output of the default run).
FIGURES = (
    "env.step Lift",
    "env.step Feed",
    "record Grasp",
    "record Feed, 1 worker",
    "record Feed, 2 workers",
)
#: What `--smoke` changes (flags given explicitly still win): 2 Feed episodes, one per worker of two.
SMOKE = {"steps": 20, "episodes": 2, "grasp_episodes": 1, "objects": ["drill"]}


def step_rate(name: str, steps: int, **task_kwargs) -> tuple[float, float]:
    """robosuite env.step calls per second of `name` (Panda, joint-velocity control, no camera), per
    second of wall time and per second of this process' CPU time."""
    kwargs = {"hard_reset": False, **task_kwargs}
    if name == "Lift":  # our tasks build this controller themselves
        kwargs |= {"robots": "Panda", "controller_configs": joint_velocity_controller_config(1.0)}
        kwargs |= {"use_camera_obs": False, "has_offscreen_renderer": False}
    env = robosuite.make(name, **kwargs)
    env.reset()
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, size=(steps, env.action_dim))
    start, cpu_start = time.perf_counter(), time.process_time()
    for action in tqdm(actions, desc=f"env.step {name}", leave=False):
        env.step(action)
    rates = steps / (time.perf_counter() - start), steps / (time.process_time() - cpu_start)
    env.close()
    return rates


def record_rate(root: Path, episodes: int, workers: int, env_cfg=None) -> tuple[float, float, float]:
    """Frames recorded per second and the wall time of a recording (no video; Feed by default), startup
    included, and the frames per second of this process' CPU time (meaningful for one worker)."""
    cfg = RecordConfig(
        env=RobosuiteFeedConfig() if env_cfg is None else env_cfg,
        dataset=DatasetRecordConfig(repo_id="local/bench", root=str(root), num_episodes=episodes),
        num_workers=workers,
    )
    start, cpu_start = time.perf_counter(), time.process_time()
    dataset = record_dataset(cfg)
    elapsed = time.perf_counter() - start
    return dataset.num_frames / elapsed, elapsed, dataset.num_frames / (time.process_time() - cpu_start)


def bench_cook(steps: int, episodes: int) -> None:
    """robosuite_cook: env.step against Lift in the same run, and recording against raw env.step."""
    rates = {name: step_rate(name, steps)[0] for name in ("Lift", "Cook")}
    for name, rate in rates.items():
        print(f"env.step {name:5s}: {rate:7.1f} steps/s  ({rate / rates['Lift']:.2f} x Lift)")
    tmp = Path(tempfile.mkdtemp(prefix="bench_cook_"))
    try:
        rate, elapsed, _ = record_rate(tmp / "cook", episodes, 1, RobosuiteCookConfig(subtask="apple"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"record Cook (apple), 1 worker: {rate:7.1f} frames/s ({rate / rates['Cook']:.0%} of raw env.step)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="env.step calls per task")
    parser.add_argument(
        "--episodes", type=int, default=80, help="Feed episodes per recording (80: the default 8000 frames)"
    )
    parser.add_argument(
        "--grasp_episodes", type=int, default=60, help="Grasp episodes per recording (60: 6600 frames)"
    )
    parser.add_argument(
        "--objects", nargs="+", choices=GRASP_VARIANTS, default=list(GRASP_VARIANTS), help="Grasp objects"
    )
    parser.add_argument("--skip_feed_recording", action="store_true", help="only record Grasp")
    parser.add_argument(
        "--cook", action="store_true", help="benchmark robosuite_cook only (--steps steps, --cook_episodes)"
    )
    parser.add_argument("--cook_episodes", type=int, default=3, help="apple episodes recorded with --cook")
    parser.add_argument("--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}")
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()

    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    if args.cook:
        bench_cook(args.steps, args.cook_episodes)
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
        return
    both = {name: step_rate(name, args.steps) for name in ("Lift", "Feed", "Pour")}
    both |= {f"Grasp {v}": step_rate("Grasp", args.steps, task_variant=v) for v in args.objects}
    rates = {name: wall for name, (wall, _) in both.items()}
    for name, rate in rates.items():
        print(f"env.step {name:12s}: {rate:7.1f} steps/s  ({rate / rates['Lift']:.2f} x Lift)")

    tmp = Path(tempfile.mkdtemp(prefix="bench_robosuite_"))
    try:
        grasp = {
            v: record_rate(tmp / f"grasp_{v}", args.grasp_episodes, 1, RobosuiteGraspConfig(task_variant=v))
            for v in args.objects
        }
        if not args.skip_feed_recording:
            single, single_time, single_cpu = record_rate(tmp / "w1", args.episodes, workers=1)
            double, double_time, _ = record_rate(tmp / "w2", args.episodes, workers=2)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for v, (rate, elapsed, cpu_rate) in grasp.items():
        wall, cpu = rate / rates[f"Grasp {v}"], cpu_rate / both[f"Grasp {v}"][1]
        print(
            f"record Grasp {v:6s}, 1 worker: {rate:7.1f} frames/s ({wall:.0%} of raw env.step; "
            f"{cpu:.0%} per CPU second), {elapsed:.1f} s"
        )
    if args.skip_feed_recording:
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
        return
    share = single / rates["Feed"]
    print(
        f"record Feed, 1 worker : {single:7.1f} frames/s ({share:.0%} of raw env.step), {single_time:.1f} s"
    )
    cpu_share = single_cpu / both["Feed"][1]
    print(
        f"  per CPU second     : {single_cpu:7.1f} frames/s ({cpu_share:.0%} of raw env.step per CPU second)"
    )
    speed_up = single_time / double_time
    print(f"record Feed, 2 workers: {double:7.1f} frames/s, {double_time:.1f} s (speed-up {speed_up:.2f}x)")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
