"""The operator's interface learners on known interfaces: a map that rotates across the workspace, and
fixed maps (`--env.operator.learner`; validation in scripts/operator_learner.py, docs/operators.md)."""

from dataclasses import dataclass, field

import draccus
import numpy as np
import pytest

from lerobot_latent.operators import (
    OperatorConfig,
    OperatorView,
    PositionalRLSInterfaceModel,
    RationalOperatorConfig,
    RLSInterfaceModel,
)
from lerobot_latent.operators.linear import LinearInterface, run_episode

STEP_S, TOL, SPEED = 0.1, 0.02, 0.02
ROTATING = LinearInterface([SPEED * np.eye(2)], twist=8.0)  # the stick's effect turns 8 rad per metre in x
FIXED = {
    "1-axis": LinearInterface([SPEED * np.array([[0.8], [0.6]])]),
    "2-axis": LinearInterface(
        [SPEED * np.array([[np.cos(2.0), -np.sin(2.0)], [np.sin(2.0), np.cos(2.0)]]) @ np.diag([1.0, 0.6])]
    ),
    # End-Effector teleoperation: x-y in mode 0, z in mode 1
    "2-mode": LinearInterface(
        [
            SPEED * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
            SPEED * np.array([[0.0, 0.0]] * 2 + [[0.0, 1.0]]),
        ]
    ),
}


def _prequential_error(model: RLSInterfaceModel, interface: LinearInterface, steps: int, seed: int):
    """Relative one-step error of each step's prediction, made before learning from it, on a random walk."""
    rng, position, errors = np.random.default_rng(seed), np.zeros(interface.maps[0].shape[0]), []
    for _ in range(steps):
        latent = rng.uniform(-1.0, 1.0, interface.axes)
        after = interface.step(position, latent, 0)
        delta = after - position
        errors.append(np.linalg.norm(model.predict(latent, 0, position)[0] - delta) / np.linalg.norm(delta))
        model.update(latent, 0, delta, position)
        position = after
    return np.array(errors)


def test_positional_learner_follows_a_map_that_rotates_across_the_workspace():
    for seed in range(3):
        errors = {
            cls: _prequential_error(cls(axes=2, dim=2, forgetting=0.95), ROTATING, 300, seed)
            for cls in (RLSInterfaceModel, PositionalRLSInterfaceModel)
        }
        before = {cls: e[:3].mean() for cls, e in errors.items()}
        after = {cls: e[100:].mean() for cls, e in errors.items()}
        assert min(before.values()) > 0.5  # no knowledge at first
        assert after[PositionalRLSInterfaceModel] < 0.5 * after[RLSInterfaceModel], after
        assert after[PositionalRLSInterfaceModel] < 0.2, after


def test_positional_learner_converges_on_a_fixed_map_with_bias():
    rng = np.random.default_rng(0)
    true_map, bias = rng.normal(size=(3, 2)), np.array([0.1, -0.2, 0.05])
    model = PositionalRLSInterfaceModel(axes=2, dim=3, forgetting=1.0)
    position = np.array([0.5, -0.2, 1.0])  # a workspace away from the origin
    assert np.allclose(model.predict(rng.uniform(-1, 1, (4, 2)), 0, position), 0.0)
    for _ in range(300):
        u = rng.uniform(-1, 1, 2)
        delta = true_map @ u + bias + 1e-3 * rng.normal(size=3)
        model.update(u, 0, delta, position)
        position = position + 0.01 * delta
    test = rng.uniform(-1, 1, (50, 2))
    assert np.abs(model.predict(test, 0, position) - (test @ true_map.T + bias)).max() < 5e-3
    assert model.familiar(0)
    with pytest.raises(ValueError, match="position"):
        model.predict(test, 0)


def test_learner_flag_selects_the_model_and_refuses_unknown_names():
    @dataclass
    class Env:
        operator: OperatorConfig = field(default_factory=RationalOperatorConfig)

    for name, cls in (("linear", RLSInterfaceModel), ("positional", PositionalRLSInterfaceModel)):
        cfg = draccus.parse(Env, args=["--operator.type=rational", f"--operator.learner={name}"]).operator
        operator = cfg.make(2, 1, 0, step_s=STEP_S)
        operator.reset(np.random.default_rng(0))
        operator.act(OperatorView(np.zeros(2), np.ones(2), TOL))
        assert type(operator.learner) is cls
    with pytest.raises(ValueError, match="--env.operator.learner=local"):
        RationalOperatorConfig(learner="local")


def _episodes(learner: str, interface: LinearInterface, participants: int = 4, episodes: int = 3):
    out = []
    for seed in range(participants):
        operator = RationalOperatorConfig(learner=learner).make(
            interface.axes, interface.num_modes, seed, step_s=STEP_S
        )
        goals = np.random.default_rng(100 + seed)
        for e in range(episodes):
            dim = interface.maps[0].shape[0]
            goal = goals.uniform(-0.3, 0.3, dim)
            if interface.axes == 1:
                goal = interface.maps[0][:, 0] / SPEED * goals.choice([-1.0, 1.0]) * goals.uniform(0.1, 0.3)
            if dim == 3:
                goal[2] = goals.choice([-1.0, 1.0]) * goals.uniform(0.1, 0.3)
            out.append(
                run_episode(
                    operator, interface, np.zeros(dim), goal, TOL, 300, np.random.default_rng([seed, e])
                )
            )
    return out


@pytest.mark.parametrize("name", list(FIXED))
def test_positional_operator_is_no_worse_on_fixed_maps(name):
    times = {}
    for learner in ("linear", "positional"):
        episodes = _episodes(learner, FIXED[name])
        assert all(e.done_step is not None and e.final_error <= TOL for e in episodes), (name, learner)
        times[learner] = np.mean([e.done_step for e in episodes])
    assert times["positional"] <= 1.15 * times["linear"], times


def test_positional_operator_is_faster_on_a_rotating_map():
    paths = {}
    for learner in ("linear", "positional"):
        episodes = _episodes(learner, ROTATING)
        if learner == "positional":
            assert all(e.done_step is not None and e.final_error <= TOL for e in episodes)
        paths[learner] = np.mean([e.path_length / np.linalg.norm(e.goal) for e in episodes])
    assert paths["positional"] < 0.7 * paths["linear"], paths
