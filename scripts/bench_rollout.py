"""Env steps/s through LeRobot's own rollout (`lerobot.scripts.lerobot_eval.rollout`, what `lerobot-eval`
runs) against the raw env stepping the same actions, in the same run, on planar_sine and robosuite_feed.

Each task gets a briefly trained latent_action cAE (recorded and trained here, loaded back from its saved
checkpoint with its processors, as lerobot-eval loads it). Three rates per task, no rendering:

- `raw env`: the task env alone (`cfg.make_env()`), replaying the actions the rollout executed;
- `+ operator`: the same with its operator wrapper (`OperatorEnv`), replaying the same actions;
- `lerobot rollout`: `rollout()` over a SyncVectorEnv: operator, LeRobot's observation preprocessing,
  the policy's pre/post-processors and its decoder, per step.

The operator is a light scripted one (a smooth random stick wave) unless `--operator=<registered type>`
(e.g. `rational`) is given, so the default measures the loop rather than an operator model.

The checkpoints are made once; the rates are measured for the previous code (the reference commit,
`reference_code.py`) and the current code in alternating rounds of one run, and printed as medians
over the rounds. Target: planar_sine's `lerobot rollout` ≥ 0.5× its raw env.

    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_rollout.py [--tasks=planar_sine]
    PYNPUT_BACKEND=dummy MUJOCO_GL=egl .venv/bin/python scripts/bench_rollout.py --smoke    # as CI runs it

`--smoke` shrinks the sizes (planar_sine only, one sub-env, the fewest episodes, a few training and
rollout steps, the current code alone in one round) so that the run takes seconds: its figures are not
measurements.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("PYNPUT_BACKEND", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from lerobot.configs.default import DatasetConfig  # noqa: E402
from lerobot.envs.factory import make_env, make_env_pre_post_processors  # noqa: E402
from lerobot.policies.factory import get_policy_class, make_pre_post_processors  # noqa: E402
from lerobot.scripts.lerobot_eval import rollout  # noqa: E402
from lerobot.utils.constants import ACTION  # noqa: E402
from reference_code import REFERENCE_COMMIT, Versions  # noqa: E402

import lerobot_policy_latent_action  # noqa: E402, F401  (registers the policy and the env types)
from lerobot_latent.foundations.operator_contract import Operator, OperatorConfig, OperatorInput, OperatorView  # noqa: E402
from lerobot_latent.foundations.operator_input import BUTTONS  # noqa: E402
from lerobot_latent.policies.latent_action import LatentActionConfig  # noqa: E402
from lerobot_latent.recording.record import DatasetRecordConfig, RecordConfig, record_dataset  # noqa: E402
from lerobot_latent.tasks.base import LatentTaskConfig  # noqa: E402
from lerobot_latent.tasks.planar.configs import PlanarSineEnvConfig  # noqa: E402
from lerobot_latent.tasks.robosuite import RobosuiteFeedConfig  # noqa: E402
from lerobot_latent.training.train import FastTrainConfig, save_run  # noqa: E402
from lerobot_latent.training.trainer import train_latent_policy  # noqa: E402

#: The three rates printed per task, the raw env's first (what the smoke test looks for in the output).
FIGURES = ("raw env", "+ operator", "lerobot rollout")
#: What `--smoke` changes (flags given explicitly still win).
SMOKE = {
    "tasks": "planar_sine",
    "batch_size": 1,
    "planar_episodes": 2,
    "train_steps": 10,
    "rollout_steps": 10,
    "rounds": 1,
    "reference": "none",
}


class WaveOperator(Operator):
    """A smooth random stick wave that never presses a button."""

    def __init__(self, axes: int):
        self.axes = axes

    def reset(self, rng: np.random.Generator) -> None:
        self.phase, self.t = rng.uniform(0, 2 * np.pi, self.axes), 0

    def act(self, view: OperatorView) -> OperatorInput:
        self.t += 1
        return OperatorInput(latent=np.sin(0.2 * self.t + self.phase), buttons=np.zeros(len(BUTTONS)))


@OperatorConfig.register_subclass("bench_wave")
@dataclass
class WaveOperatorConfig(OperatorConfig):
    def make(self, axes: int, num_modes: int, seed: int, step_s: float | None = None) -> WaveOperator:
        return WaveOperator(axes)


def checkpoint(cfg: LatentTaskConfig, root: Path, episodes: int, steps: int) -> Path:
    """Record `episodes` demonstrations and save a briefly trained cAE with `latent_dim = operator_axes`."""
    data = DatasetRecordConfig(repo_id=f"local/{cfg.type}", root=str(root / "data"), num_episodes=episodes)
    dataset = record_dataset(RecordConfig(env=cfg, dataset=data))
    policy_cfg = LatentActionConfig(model="cae", latent_dim=cfg.operator_axes)
    result = train_latent_policy(policy_cfg, dataset, steps=steps, batch_size=128, progress=False)
    run = FastTrainConfig(dataset=DatasetConfig(repo_id=data.repo_id), policy=result.policy.config)
    return save_run(result, root / "run", run)


def replay_rate(cfg: LatentTaskConfig, actions: np.ndarray, seeds: list[int], with_operator: bool) -> float:
    """Steps/s of single envs replaying `actions` (batch, steps, dim) from the rollout's seeds."""
    envs = [cfg.make_env(with_operator=with_operator) for _ in seeds]
    for env, seed in zip(envs, seeds, strict=True):
        env.reset(seed=seed)
    start = time.perf_counter()
    for t in range(actions.shape[1]):
        for i, env in enumerate(envs):
            env.step(actions[i, t])
    elapsed = time.perf_counter() - start
    for env in envs:
        env.close()
    return actions.shape[0] * actions.shape[1] / elapsed


def task_config(name: str, operator: str) -> LatentTaskConfig:
    """The benchmarked task's config, with `operator` (a registered operator type) and no rendering."""
    config = {"planar_sine": PlanarSineEnvConfig, "robosuite_feed": RobosuiteFeedConfig}[name]
    return config(operator=OperatorConfig.get_choice_class(operator)(), render_mode=None)


#: Target ratio of `lerobot rollout` to `raw env` per task (None: none).
TARGETS = {"planar_sine": 0.5, "robosuite_feed": None}


def rates(
    task: str, operator: str, path: str, batch_size: int, rollout_steps: int | None
) -> dict[str, float]:
    """The three rates of `task` with the checkpoint at `path` (in this process's code)."""
    torch.set_num_threads(1)
    return bench(task_config(task, operator), Path(path), batch_size, rollout_steps)


def bench(cfg: LatentTaskConfig, path: Path, batch_size: int, rollout_steps: int | None) -> dict[str, float]:
    """The three rates (module docstring) of rollouts `rollout_steps` long (`None`: whole episodes)."""
    if rollout_steps is not None:
        cfg = dataclasses.replace(cfg, episode_length=rollout_steps)
    policy = get_policy_class("latent_action").from_pretrained(path)
    pre, post = make_pre_post_processors(
        policy.config,
        pretrained_path=str(path),
        preprocessor_overrides={"device_processor": {"device": "cpu"}},
    )
    env_pre, env_post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=policy.config)
    vec = make_env(cfg, n_envs=batch_size)[cfg.type][0]
    seeds = list(range(batch_size))
    rollout(vec, policy, env_pre, env_post, pre, post, seeds=seeds)  # warm-up (first-call costs)
    start = time.perf_counter()
    data = rollout(vec, policy, env_pre, env_post, pre, post, seeds=seeds)
    elapsed = time.perf_counter() - start
    vec.close()
    actions = data[ACTION].numpy()
    raw, operator, lerobot = FIGURES
    return {
        raw: replay_rate(cfg, actions, seeds, with_operator=False),
        operator: replay_rate(cfg, actions, seeds, with_operator=True),
        lerobot: actions.shape[0] * actions.shape[1] / elapsed,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--operator", default="bench_wave", help="operator type (e.g. rational)")
    parser.add_argument("--batch_size", type=int, default=4, help="sub-envs of the rollout's vector env")
    parser.add_argument("--tasks", default="planar_sine,robosuite_feed", help="comma-separated tasks")
    parser.add_argument("--planar_episodes", type=int, default=10, help="planar_sine episodes recorded")
    parser.add_argument("--feed_episodes", type=int, default=2, help="robosuite_feed episodes recorded")
    parser.add_argument("--train_steps", type=int, default=200, help="training steps of each cAE")
    parser.add_argument("--rollout_steps", type=int, help="steps per rollout (default: the task's episode)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per version")
    parser.add_argument(
        "--reference", default=REFERENCE_COMMIT, help="commit of the previous code ('none': skip it)"
    )
    parser.add_argument("--smoke", action="store_true", help=f"tiny sizes for CI: {SMOKE}")
    if parser.parse_args().smoke:
        parser.set_defaults(**SMOKE)
    args = parser.parse_args()
    torch.set_num_threads(1)
    reference = None if args.reference == "none" else args.reference
    tasks = args.tasks.split(",")
    if unknown := sorted(set(tasks) - set(TARGETS)):
        raise SystemExit(f"--tasks: unknown {unknown}; choose from {sorted(TARGETS)}.")
    episodes = {"planar_sine": args.planar_episodes, "robosuite_feed": args.feed_episodes}
    with tempfile.TemporaryDirectory(prefix="bench_rollout_") as tmp:
        paths = {
            name: checkpoint(
                task_config(name, args.operator), Path(tmp) / name, episodes[name], args.train_steps
            )
            for name in tasks
        }
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        with Versions("bench_rollout", reference) as versions:
            measured = {
                name: versions.interleaved(
                    "rates",
                    name,
                    args.operator,
                    str(paths[name]),
                    args.batch_size,
                    args.rollout_steps,
                    rounds=args.rounds,
                )
                for name in tasks
            }
        print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print(
        f"medians over {args.rounds} alternating rounds per version"
        + (f"; previous code: commit {reference}" if reference else "")
    )
    for name, results in measured.items():
        for version, rounds in results.items():
            ratios = [r[FIGURES[2]] / r[FIGURES[0]] for r in rounds]
            for label in rounds[0]:
                rate = np.median([r[label] for r in rounds])
                print(f"{name:15s} {version:9s} {label:16s}: {rate:8.1f} env steps/s")
            target = TARGETS[name]
            goal = f" (target ≥ {target:g} x)" if target else ""
            print(f"{name:15s} {version:9s} lerobot rollout / raw env: {np.median(ratios):.2f} x{goal}")


if __name__ == "__main__":
    main()
