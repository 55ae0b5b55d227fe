"""Running one condition of a study through LeRobot's own evaluation (`eval_policy_all`).

A condition is a policy checkpoint (any interface type) evaluated on a task env that carries the
simulated operator. Sub-env `i` of the vector env is participant `start_seed + i` in every condition
(set before its first reset, so also without familiarization trials; an env config's own `participant`
is every sub-env's), so every condition meets the same people. Each participant first has
`familiarization` unrecorded trials (the operator learns the interface), then `trials` recorded ones;
the wrapper's episode records give the per-trial measures. A study of several tasks per condition (the
cooking study's sub-tasks, then the recipe) passes one `operators` dict to every `run_condition` of a
condition, so what each participant has learned carries over from task to task (the vector env is
synchronous: the operators live in this process).
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.envs.utils import close_envs
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy_all

from lerobot_latent.foundations.checkpoint_files import refuse_unsafe_processors
from lerobot_latent.foundations.operator_contract import Operator
from lerobot_latent.foundations.policy_config import load_policy_config
from lerobot_latent.operators.env import EpisodeRecord
from lerobot_latent.policies.latent_action.guard import in_control
from lerobot_latent.tasks.base import LatentTaskConfig

#: Seed of the first participant's first reset; recorded trials start `RECORDED_SEED_OFFSET` later.
RECORDED_SEED_OFFSET = 100_000


@dataclass(frozen=True)
class Trial:
    """The measures of one recorded trial (the paper's dependent measures), and the task's own measures
    at the trial's end (`metrics`, from `info`: e.g. Grasp's achieved style) beside its hidden `goal`;
    `metrics_max`/`metrics_min` are each measure's extremes over the trial (how far it got). `success`
    is the study's success (done pressed with the task's check holding); `reached` whether the task's
    check held at any step of the trial (a success has reached, whatever the field says). With a guard
    (`--env.guard`): `fallback_share`, the share of the trial's steps with the fallback in control
    (α < 0.5), and `hand_overs`, how often control changed hands."""

    participant: int
    success: bool
    completion_time_s: float
    joystick_input: float
    trajectory_length_m: float
    path: np.ndarray
    robot_states: np.ndarray
    metrics: dict[str, float] = field(default_factory=dict)
    goal: tuple[float, ...] = ()
    metrics_max: dict[str, float] = field(default_factory=dict)
    metrics_min: dict[str, float] = field(default_factory=dict)
    reached: bool = False
    fallback_share: float = 0.0
    hand_overs: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "reached", bool(self.reached or self.success))


def trial_json(trial: Trial) -> dict:
    """One trial for a study's `trials.json`: its measures and path (the robot states are left out)."""
    fields = {f.name: getattr(trial, f.name) for f in dataclasses.fields(trial) if f.name != "robot_states"}
    return fields | {"path": trial.path.tolist()}


#: The array fields of a `Trial`.
TRIAL_ARRAYS = ("path", "robot_states")


def write_trials(trials: list[Trial], path: Path) -> None:
    """Keep a finished condition's trials in `path` (JSON, exact: floats round-trip, arrays with their
    dtype and shape), written atomically."""
    rows = [
        {f.name: getattr(trial, f.name) for f in dataclasses.fields(trial) if f.name not in TRIAL_ARRAYS}
        | {name: _array_json(getattr(trial, name)) for name in TRIAL_ARRAYS}
        for trial in trials
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = path.with_name(f".{path.name}.tmp")
    staging.write_text(json.dumps(rows))
    os.replace(staging, path)


def read_trials(path: Path) -> list[Trial]:
    """The trials `write_trials` kept in `path`."""
    return [
        Trial(**row | {"goal": tuple(row["goal"])} | {name: _array_of(row[name]) for name in TRIAL_ARRAYS})
        for row in json.loads(path.read_text())
    ]


def _array_json(array: np.ndarray) -> dict:
    return {"dtype": str(array.dtype), "shape": list(array.shape), "values": array.reshape(-1).tolist()}


def _array_of(entry: dict) -> np.ndarray:
    return np.asarray(entry["values"], dtype=entry["dtype"]).reshape(entry["shape"])


def measure(record: EpisodeRecord, dt: float) -> Trial:
    """A trial's measures: success when done was pressed (a timeout without done is a failure), reached
    when the task's check (`info["is_success"]`) held at any step, time to the end, integrated stick
    magnitude and the end-effector path length."""
    return Trial(
        participant=record.participant,
        success=bool(record.done_pressed and record.success[-1]),
        completion_time_s=record.steps * dt,
        joystick_input=record.joystick_input(dt),
        trajectory_length_m=record.trajectory_length(),
        path=np.asarray(record.end_effector),
        robot_states=np.asarray(record.robot_state),
        metrics=dict(record.metrics),
        goal=tuple(float(g) for g in np.asarray(record.goal).reshape(-1)),
        metrics_max=dict(record.metrics_max),
        metrics_min=dict(record.metrics_min),
        reached=bool(any(record.success)),
        **guard_measures(record.guard_alpha[:-1]),
    )


def guard_measures(alphas: list[float]) -> dict:
    """The share of steps under the fallback and the hand-overs, from α at each step the policy acted."""
    owners = [in_control(alpha) for alpha in alphas]
    return {
        "fallback_share": float(np.mean([owner == "fallback" for owner in owners])) if owners else 0.0,
        "hand_overs": sum(a != b for a, b in zip(owners, owners[1:], strict=False)),
    }


def run_condition(
    env_cfg: LatentTaskConfig,
    policy_path: Path,
    participants: int,
    familiarization: int,
    trials: int,
    start_seed: int = 0,
    operators: dict[int, Operator] | None = None,
) -> list[Trial]:
    """Evaluate the checkpoint at `policy_path` with LeRobot's `eval_policy_all`; return the recorded
    trials of every participant, in order (`run_records`, measured).

    `operators` (participant index → operator): the participants' operators from an earlier run of the
    same condition, used instead of new ones; every participant's operator is stored back into it.
    """
    records = run_records(env_cfg, policy_path, participants, familiarization, trials, start_seed, operators)
    return [measure(record, 1.0 / env_cfg.fps) for record in records]


def run_records(
    env_cfg: LatentTaskConfig,
    policy_path: Path,
    participants: int,
    familiarization: int,
    trials: int,
    start_seed: int = 0,
    operators: dict[int, Operator] | None = None,
) -> list[EpisodeRecord]:
    """What `run_condition` runs, as the env wrapper recorded it: the `EpisodeRecord` of every recorded
    trial (participant by participant, in order), each step's state and action included."""
    refuse_unsafe_processors(policy_path)
    policy_cfg = load_policy_config(policy_path)
    policy_cfg.pretrained_path = Path(policy_path)
    policy_cfg.device = "cpu"
    envs = make_env(env_cfg, n_envs=participants)
    try:
        policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg).eval()
        preprocessor, postprocessor = make_pre_post_processors(
            policy_cfg=policy_cfg, pretrained_path=policy_cfg.pretrained_path
        )
        env_preprocessor, env_postprocessor = make_env_pre_post_processors(
            env_cfg=env_cfg, policy_cfg=policy_cfg
        )
        processors = (env_preprocessor, env_postprocessor, preprocessor, postprocessor)
        vector_env = next(iter(next(iter(envs.values())).values()))
        if env_cfg.participant is None:  # sub-env i is participant start_seed + i, whatever its first reset
            vector_env.set_attr("participant", [start_seed + i for i in range(participants)])
        if operators:
            vector_env.set_attr("operator", [operators.get(i) for i in range(participants)])
        phases = [(familiarization, start_seed), (trials, start_seed + RECORDED_SEED_OFFSET)]
        with torch.no_grad():
            for count, seed in phases:
                if count > 0:
                    eval_policy_all(
                        envs, policy, *processors, n_episodes=count * participants, start_seed=seed
                    )
        records = vector_env.get_attr("episodes")
        if operators is not None:
            operators.update(enumerate(vector_env.get_attr("operator")))
    finally:
        close_envs(envs)
    recorded_seeds = set(
        range(start_seed + RECORDED_SEED_OFFSET, start_seed + RECORDED_SEED_OFFSET + trials * participants)
    )
    return [
        record
        for participant_records in records
        for record in participant_records
        if record.seed in recorded_seeds
    ]
