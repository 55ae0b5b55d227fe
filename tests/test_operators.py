"""The simulated operators: the interface learner, the noisy-rational operator, its expert, the population."""

import dataclasses
from dataclasses import dataclass, field

import draccus
import numpy as np
import pytest

from lerobot_latent.foundations.operator_input import DONE, GRIPPER, MODE
from lerobot_latent.operators import (
    ExpertOperatorConfig,
    NoOperatorConfig,
    OperatorConfig,
    OperatorView,
    PopulationRanges,
    RationalOperatorConfig,
    RLSInterfaceModel,
)
from lerobot_latent.operators.linear import LinearInterface, run_episode
from lerobot_latent.operators.rational import stick_grid

STEP_S = 0.1  # a 10 Hz task
TOL = 0.02
SPEED = 0.02  # full deflection moves 2 cm per step


def _rotation(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


INTERFACES = {
    # a 1-axis stick moving the point along a line
    "1-axis": LinearInterface([SPEED * np.array([[0.8], [0.6]])]),
    # a 2-axis stick whose axes are rotated and scaled relative to the task (unknown to the operator)
    "2-axis": LinearInterface([SPEED * _rotation(2.0) @ np.diag([1.0, 0.6])]),
    # a 2-axis stick whose effect turns by up to ~70 degrees across the workspace (state-dependent)
    "state-dependent": LinearInterface([SPEED * np.eye(2)], twist=4.0),
    # two modes in 3-D: the stick moves x-y in mode 0 and z in mode 1 (the goal needs both)
    "2-mode": LinearInterface(
        [
            SPEED * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
            SPEED * np.array([[0.0, 0.0]] * 2 + [[0.0, 1.0]]),
        ]
    ),
}


def _goal(name: str, rng: np.random.Generator) -> np.ndarray:
    if name == "1-axis":
        return np.array([0.8, 0.6]) * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.3)
    if name == "2-mode":
        return np.concatenate([rng.uniform(-0.3, 0.3, 2), rng.choice([-1.0, 1.0], 1) * rng.uniform(0.1, 0.3)])
    return rng.uniform(-0.3, 0.3, 2)


def _study(cfg, name, participants=4, episodes=3, max_steps=300):
    """Every episode of `participants` operators, each driving interface `name` for `episodes` episodes."""
    interface, out = INTERFACES[name], []
    for seed in range(participants):
        operator = cfg.make(interface.axes, interface.num_modes, seed, step_s=STEP_S)
        goals = np.random.default_rng(100 + seed)
        for e in range(episodes):
            start = np.zeros(interface.maps[0].shape[0])
            episode = run_episode(
                operator,
                interface,
                start,
                _goal(name, goals),
                TOL,
                max_steps,
                np.random.default_rng([seed, e]),
                oracle=isinstance(cfg, ExpertOperatorConfig),
            )
            out.append(episode)
    return out


# -- the interface learner ----------------------------------------------------------------------------


def test_learner_converges_on_a_linear_interface_with_bias():
    rng = np.random.default_rng(0)
    true_map, bias = rng.normal(size=(3, 2)), np.array([0.1, -0.2, 0.05])
    model = RLSInterfaceModel(axes=2, dim=3, forgetting=1.0)
    assert np.allclose(model.predict(rng.uniform(-1, 1, (4, 2)), 0), 0.0)  # no knowledge at first
    for _ in range(200):
        u = rng.uniform(-1, 1, 2)
        model.update(u, 0, true_map @ u + bias + 1e-3 * rng.normal(size=3))
    test = rng.uniform(-1, 1, (50, 2))
    assert np.abs(model.predict(test, 0) - (test @ true_map.T + bias)).max() < 5e-3
    assert np.abs(model.predict(np.zeros(2), 0)[0] - bias).max() < 5e-3  # moves at rest: the bias


def test_learner_tracks_an_effect_that_changes_with_forgetting():
    rng = np.random.default_rng(1)

    def true_map(t):  # the effect rotates by 90 degrees over the run (a state-dependent latent action)
        return _rotation(np.pi / 2 * t / 400)

    errors = {}
    for forgetting in (0.9, 1.0):
        model, err = RLSInterfaceModel(axes=2, dim=2, forgetting=forgetting), []
        for t in range(400):
            u = rng.uniform(-1, 1, 2)
            model.update(u, 0, true_map(t) @ u)
            if t >= 350:
                err.append(np.abs(model.predict(np.eye(2), 0) - true_map(t).T).max())
        errors[forgetting] = np.mean(err)
    assert errors[0.9] < 0.05
    assert errors[1.0] > 5 * errors[0.9]


def test_learner_keeps_modes_apart_and_ignores_non_finite_samples():
    model = RLSInterfaceModel(axes=1, dim=1, num_modes=2, forgetting=1.0)
    for u in np.linspace(-1, 1, 10):
        model.update([u], 1, [2.0 * u])
        model.update([u], 1, [np.nan])
    assert np.allclose(model.predict([[1.0]], 1), 2.0, atol=1e-2)
    assert np.allclose(model.predict([[1.0]], 0), 0.0)
    assert model.familiar(1) and not model.familiar(0)
    with pytest.raises(ValueError, match="mode"):
        model.predict([[1.0]], 2)


# -- the operator -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(INTERFACES))
def test_operator_reaches_the_target_and_presses_done_there(name):
    episodes = _study(RationalOperatorConfig(), name)
    for episode in episodes:
        assert episode.done_step is not None, f"{name}: no done press in {len(episode.latents)} steps"
        assert episode.final_error <= TOL, f"{name}: done pressed {episode.final_error:.3f} from the goal"
    if name == "2-mode":
        presses = np.concatenate([e.buttons[:, MODE] for e in episodes])
        assert presses.sum() >= len(episodes)  # it switched modes to reach z
        assert not np.any(presses[1:] * presses[:-1])  # a press, then a release: never twice in a row


def test_operator_inputs_are_finite_and_within_limits():
    cfg = RationalOperatorConfig(noise=(0.5, 0.5))  # noisy enough to hit the limits
    for name in INTERFACES:
        for episode in _study(cfg, name, participants=2, episodes=1, max_steps=100):
            assert np.all(np.isfinite(episode.latents)) and np.all(np.abs(episode.latents) <= 1.0)
            assert set(np.unique(episode.buttons)) <= {0.0, 1.0}
    operator = cfg.make(2, 1, 0, step_s=STEP_S)
    operator.reset(np.random.default_rng(0))
    for position in ([0.0, 0.0], [np.nan, 0.0], [np.inf, 1.0], [0.0, 0.0]):
        action = operator.act(OperatorView(np.array(position), np.array([0.1, 0.0]), TOL))
        assert np.all(np.isfinite(action.latent)) and np.all(np.abs(action.latent) <= 1.0)


def test_operator_does_not_press_done_away_from_the_final_target():
    # the interface only moves x; the target is 5 tolerances off in y: unreachable, never "done"
    interface = LinearInterface([SPEED * np.array([[1.0, 0.0], [0.0, 0.0]])])
    operator = RationalOperatorConfig().make(2, 1, 0, step_s=STEP_S)
    episode = run_episode(
        operator, interface, np.zeros(2), np.array([0.1, 5 * TOL]), TOL, 200, np.random.default_rng(0)
    )
    assert episode.done_step is None
    # at the target, but not the final one: no done press either
    operator.reset(np.random.default_rng(1))
    for _ in range(20):
        view = OperatorView(np.zeros(2), np.zeros(2), TOL, final=False)
        assert operator.act(view).buttons[DONE] == 0.0


def test_operator_acts_on_what_it_saw_a_reaction_time_ago():
    interface = LinearInterface([SPEED * np.eye(2)], bias=np.array([0.001, 0.0]))  # moves every step
    operator = RationalOperatorConfig().make(2, 1, 0, step_s=0.05)  # 20 Hz: 0.2-0.3 s is 4-6 steps
    assert operator.delay == round(operator.params.reaction_time_s / 0.05) and 4 <= operator.delay <= 6
    operator.reset(np.random.default_rng(0))
    position, target = np.zeros(2), np.array([0.2, 0.1])
    for step in range(operator.delay + 3):
        action = operator.act(OperatorView(position.copy(), target, TOL))
        position = interface.step(position, action.latent, 0)
        # the motion of step 0 is seen (and learned from) only a reaction time after it happened
        assert np.any(operator.learner.theta != 0) == (step >= operator.delay + 1)


@pytest.mark.parametrize("cfg", [RationalOperatorConfig(), ExpertOperatorConfig()])
def test_operator_presses_the_gripper_button_for_a_wish_a_reaction_time_late(cfg):
    interface = INTERFACES["2-axis"]
    operator = cfg.make(2, 1, 0, step_s=0.05)
    operator.reset(np.random.default_rng(0))
    delay, position, target = operator.delay, np.zeros(2), np.array([0.2, 0.1])
    wishes = [None] * 3 + [1.0] * 20 + [-1.0] * 20
    presses = []
    for wish in wishes:
        view = OperatorView(position.copy(), target, TOL, final=False, gripper=wish)
        view = dataclasses.replace(view, effect=interface.oracle(position.copy()))
        action = operator.act(view)
        presses.append(action.buttons[GRIPPER])
        position = interface.step(position, action.latent, 0)
    expected = np.zeros(len(wishes))
    expected[3 + delay], expected[23 + delay] = 1.0, -1.0  # once per change of the wish, when seen
    assert np.array_equal(presses, expected)
    # the same participant without wishes never touches the gripper button
    episode = _study_one(RationalOperatorConfig(), 0, 0)
    assert not np.any(episode.buttons[:, GRIPPER])
    with pytest.raises(ValueError, match="gripper"):
        operator.act(OperatorView(position, target, TOL, gripper=0.5))


def test_operator_is_deterministic_for_a_seed():
    def inputs(seed, episode_seed):
        cfg = RationalOperatorConfig()
        episode = _study_one(cfg, seed, episode_seed)
        return np.concatenate([episode.latents, episode.buttons], axis=1)

    assert np.array_equal(inputs(3, 7), inputs(3, 7))
    assert not np.array_equal(inputs(3, 7), inputs(4, 7))  # another participant
    assert not np.array_equal(inputs(3, 7), inputs(3, 8))  # another episode
    assert RationalOperatorConfig().sample(3) == RationalOperatorConfig().sample(3)
    assert RationalOperatorConfig().sample(3) != RationalOperatorConfig().sample(4)


def _study_one(cfg, seed, episode_seed):
    interface = INTERFACES["2-axis"]
    operator = cfg.make(2, 1, seed, step_s=STEP_S)
    return run_episode(
        operator, interface, np.zeros(2), np.array([0.2, -0.1]), TOL, 60, np.random.default_rng(episode_seed)
    )


def test_operator_learns_across_episodes():
    interface = INTERFACES["2-axis"]
    operator = RationalOperatorConfig().make(2, 1, 0, step_s=STEP_S)
    assert operator.learner is None
    episode = run_episode(
        operator, interface, np.zeros(2), np.array([0.2, 0.1]), TOL, 100, np.random.default_rng(0)
    )
    learned = operator.learner.theta.copy()
    operator.reset(np.random.default_rng(1))  # a new episode keeps what the participant learned
    assert np.array_equal(operator.learner.theta, learned)
    # where the participant has been (the default learner's map depends on the watched position)
    prediction = operator.learner.predict(np.eye(2), 0, episode.positions[-1])
    assert np.abs(prediction - interface.maps[0].T).max() < 0.2 * SPEED


def test_expert_is_at_least_as_good_as_the_learner():
    # the first episode of each participant: the learner starts from no knowledge of the interface
    times = {}
    for cfg in (RationalOperatorConfig(), ExpertOperatorConfig()):
        episodes = _study(cfg, "2-axis", participants=6, episodes=1)
        assert all(e.done_step is not None and e.final_error <= TOL for e in episodes)
        times[cfg.type] = np.mean([e.done_step for e in episodes])
    assert times["expert"] <= times["rational"]


def test_expert_needs_the_effect_in_the_view():
    operator = ExpertOperatorConfig().make(2, 1, 0, step_s=STEP_S)
    operator.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="OperatorView.effect"):
        operator.act(OperatorView(np.zeros(2), np.ones(2), TOL))
    operator.reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="shape"):
        operator.act(OperatorView(np.zeros(2), np.ones(2), TOL, effect=lambda u, m: np.zeros((1, 2))))


# -- candidates, population, configuration --------------------------------------------------------------


@pytest.mark.parametrize("axes", [1, 2, 3])
def test_stick_grid_has_zero_and_stays_within_limits(axes):
    grid = stick_grid(axes, 16, (0.25, 0.5, 1.0))
    assert np.array_equal(grid[0], np.zeros(axes))
    assert np.all(np.abs(grid) <= 1.0) and np.allclose(np.linalg.norm(grid[1:], axis=1).max(), 1.0)
    assert len(np.unique(np.round(grid, 9), axis=0)) == len(grid)


def test_population_samples_within_ranges_and_fixed_values():
    ranges = PopulationRanges()
    for seed in range(20):
        params = ranges.sample(seed)
        for name in ("beta", "reaction_time_s", "noise", "memory_s", "done_threshold"):
            low, high = getattr(ranges, name)
            assert low <= getattr(params, name) <= high
    assert PopulationRanges(beta=(5.0, 5.0)).sample(0).beta == 5.0
    params = ranges.sample(0)
    assert params.delay_steps(0.05) == round(params.reaction_time_s / 0.05)  # 0.2-0.3 s at 20 Hz: 4-6
    assert 0 < params.forgetting(0.1) < 1
    with pytest.raises(ValueError, match="noise"):
        PopulationRanges(noise=(0.2, 0.1))


def test_operator_config_parses_as_a_choice():
    @dataclass
    class Env:
        operator: OperatorConfig = field(default_factory=RationalOperatorConfig)

    cfg = draccus.parse(Env, args=["--operator.type=expert", "--operator.beta=[5,5]"])
    assert isinstance(cfg.operator, ExpertOperatorConfig) and cfg.operator.beta == (5.0, 5.0)
    assert cfg.operator.type == "expert"
    assert isinstance(draccus.parse(Env, args=["--operator.type=none"]).operator, NoOperatorConfig)
    assert OperatorConfig.default_choice_name() == "rational"
    with pytest.raises(ValueError, match="step_s"):
        RationalOperatorConfig().make(2, 1, 0)
    with pytest.raises(RuntimeError, match="reset"):
        RationalOperatorConfig().make(2, 1, 0, step_s=STEP_S).act(OperatorView(np.zeros(2), np.ones(2), TOL))


# -- the deterministic (noise-free) operator and fixed β ----------------------------------------------


@pytest.mark.parametrize("name", ["1-axis", "2-axis", "state-dependent", "2-mode"])
def test_noise_free_expert_reaches_the_goal_in_every_trial(name):
    cfg = ExpertOperatorConfig(noise_free=True)
    episodes = _study(cfg, name, participants=6, episodes=3)
    assert all(e.done_step is not None and e.final_error <= TOL for e in episodes)
    if name != "2-mode":  # nearly straight (the population expert wanders: up to 2.7x on 2-axis)
        assert max(e.path_length / np.linalg.norm(e.goal) for e in episodes) <= 1.1


def test_noise_free_operator_is_deterministic_and_leaves_the_defaults_alone():
    cfg = ExpertOperatorConfig(noise_free=True)
    params = cfg.participant(3)
    assert (params.beta, params.reaction_time_s, params.noise) == (np.inf, 0.0, 0.0)
    assert params.done_threshold == cfg.sample(3).done_threshold  # the participant's own done rule
    interface = INTERFACES["state-dependent"]

    def inputs(episode_seed):
        operator = cfg.make(2, 1, 3, step_s=STEP_S)
        episode = run_episode(
            operator, interface, np.zeros(2), np.array([0.2, -0.1]), TOL, 100,
            np.random.default_rng(episode_seed), oracle=True,
        )  # fmt: skip
        return np.concatenate([episode.latents, episode.buttons], axis=1)

    assert np.array_equal(inputs(0), inputs(1))  # no random number changes what it does
    for default in (RationalOperatorConfig(), ExpertOperatorConfig()):
        assert default.participant(3) == default.sample(3)  # the defaults draw as before


def test_fixed_beta_keeps_the_participants_other_parameters():
    cfg = RationalOperatorConfig(fixed_beta=7.0)
    for seed in range(5):
        drawn, fixed = cfg.sample(seed), cfg.participant(seed)
        assert fixed.beta == 7.0 and dataclasses.replace(drawn, beta=7.0) == fixed
    with pytest.raises(ValueError, match="fixed_beta"):
        RationalOperatorConfig(fixed_beta=-1.0)
    with pytest.raises(ValueError, match="noise_free"):
        RationalOperatorConfig(fixed_beta=3.0, noise_free=True)
