"""The eating study's speed-ups change no trial: conditions run in two worker processes with the lean
substeps of `AssistiveEnv`, the interfaces' per-state kinematics (`RowCache`) and the oracle's distinct
probes give exactly the trials of the same conditions run one after the other in this process by the code
before the speed-ups (robosuite's own control every substep, one Jacobian per row, one kinematics call
per candidate: `before_the_speed_ups`)."""

import dataclasses

import mujoco
import numpy as np
import torch

from lerobot_latent.checkpoints.make_interface import make_interface
from lerobot_latent.operators import oracle
from lerobot_latent.operators.configuration_rational import ExpertOperatorConfig, RationalOperatorConfig
from lerobot_latent.policies.end_effector import modeling_end_effector
from lerobot_latent.policies.shared_autonomy import SharedAutonomyConfig, modeling_shared_autonomy
from lerobot_latent.studies.eating import condition_operator, feed_env_config
from lerobot_latent.studies.parallel import run_conditions
from robosuite_tasks.assistive_env import AssistiveEnv

torch.set_num_threads(1)
#: One participant, one familiarization and one recorded trial of at most 1.5 s each.
SIZES = {"participants": 1, "familiarization": 1, "trials": 1, "start_seed": 0}


def motion_before(self, env, view, actions):
    """`MujocoKinematics.motion` before the speed-ups: one kinematics call per candidate."""
    task = env.task_env
    model, data = task.sim.model._model, task.sim.data._data
    saved = {name: np.array(getattr(data, name)) for name in ("qpos", *oracle.KINEMATIC_FIELDS)}
    joints, limit = task.arm_qpos_indexes, task.max_joint_velocity
    try:
        positions = []
        for row in (np.zeros(len(joints)), *np.clip(actions[:, : len(joints)], -limit, limit)):
            data.qpos[joints] = saved["qpos"][joints] + row * env.dt
            mujoco.mj_kinematics(model, data)
            positions.append(np.asarray(view.position(env), dtype=np.float64))
    finally:
        for name, value in saved.items():
            getattr(data, name)[...] = value
    return np.stack(positions[1:]) - positions[0]


def before_the_speed_ups(monkeypatch) -> None:
    """The code before the speed-ups, in this process."""
    monkeypatch.setattr(AssistiveEnv, "_lean_substep_parts", lambda self: None)  # robosuite's control
    for module in (modeling_end_effector, modeling_shared_autonomy):
        monkeypatch.setattr(module, "RowCache", lambda function: function)  # kinematics per row
    monkeypatch.setattr(oracle.MujocoKinematics, "motion", motion_before)


def assert_same_trials(first, second):
    assert [name for name, _ in first] == [name for name, _ in second]
    for (_, trials), (_, others) in zip(first, second, strict=True):
        assert len(trials) == len(others) == SIZES["participants"] * SIZES["trials"]
        for trial, other in zip(trials, others, strict=True):
            for field in dataclasses.fields(trial):
                np.testing.assert_equal(getattr(trial, field.name), getattr(other, field.name), field.name)


def test_parallel_lean_conditions_give_the_trials_of_the_sequential_robosuite_ones(tmp_path, monkeypatch):
    """High Assist (three modes, a belief) with the learning participant and with the expert."""
    policy = SharedAutonomyConfig(assistance="high_assist")
    path = make_interface(policy, feed_env_config(RationalOperatorConfig(), 3, 2), tmp_path / "high_assist")
    jobs = [
        (
            operator.type,
            feed_env_config(condition_operator(operator, path), 3, 2, time_limit_s=1.5),
            path,
            SIZES,
        )
        for operator in (RationalOperatorConfig(), ExpertOperatorConfig())
    ]
    new = sorted(run_conditions(jobs, workers=2))
    before_the_speed_ups(monkeypatch)
    old = list(run_conditions(jobs, workers=1))
    assert_same_trials(new, sorted(old))
    moved = [trial.trajectory_length_m for _, trials in new for trial in trials]
    assert min(moved) > 0.01  # the participants drove the arm, so the match is not of idle arms
