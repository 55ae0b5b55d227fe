"""Batched ensembles: the training of several seeds at once, and the controllability search over them."""

import numpy as np
import pytest
import torch
from lerobot.utils.constants import OBS_STATE

from lerobot_latent.evaluation.evaluate import EvalSettings, controllability, ensemble_controllability
from lerobot_latent.evaluation.tasks import TASKS
from lerobot_latent.policies.latent_action import LatentActionConfig
from lerobot_latent.runtime.decoder import EnsembleDecoder, FoldedDecoder, LatentDecoder
from lerobot_latent.training.data import episode_indices, load_columns, split_by_episode
from lerobot_latent.training.ensemble import train_latent_ensemble
from lerobot_latent.training.trainer import prepare_training, train_latent_policy

STEPS, BATCH = 60, 64


def states_of(policy) -> dict[str, torch.Tensor]:
    return {name: value.clone() for name, value in policy.state_dict().items()}


@pytest.mark.parametrize("model", ["vae", "cae", "cvae"])
def test_an_ensemble_of_one_seed_reproduces_the_single_run(sine_dataset, model):
    single = train_latent_policy(LatentActionConfig(model=model), sine_dataset, STEPS, BATCH, seed=3)
    [member] = train_latent_ensemble(LatentActionConfig(model=model), sine_dataset, [3], STEPS, BATCH)
    expected, got = states_of(single.policy), states_of(member.policy)
    assert expected.keys() == got.keys()
    # Parameters, latent scale norm, calibration: all of them, to float32 rounding (batched and single
    # matrix products round differently, and Adam's normalized steps carry that into the weights).
    for name in expected:
        torch.testing.assert_close(got[name], expected[name], rtol=1e-5, atol=1e-5, msg=name)
    assert member.metrics["test_mse"] == pytest.approx(single.metrics["test_mse"], rel=1e-4)
    assert member.metrics["n_test"] == single.metrics["n_test"]


def test_members_draw_their_own_minibatches_and_keep_their_own_split(sine_dataset):
    first, second, other = train_latent_ensemble(
        LatentActionConfig(model="cae"), sine_dataset, [0, 0, 1], STEPS, BATCH
    )
    a, b = states_of(first.policy), states_of(second.policy)
    # The same seed: the same initialization and test episodes, but independent minibatches and noise.
    untrained = prepare_training(LatentActionConfig(model="cae"), sine_dataset, seed=0)
    assert first.metrics["n_test"] == second.metrics["n_test"]
    assert not torch.allclose(a["model.encoder.0.weight"], b["model.encoder.0.weight"])
    for name, value in states_of(untrained.policy).items():
        if name.endswith("weight"):
            assert not torch.allclose(a[name], value), f"{name} was not trained"
    # Every member trained as well as a separately trained model would (the same order of magnitude).
    alone = train_latent_policy(LatentActionConfig(model="cae"), sine_dataset, STEPS, BATCH, seed=1)
    assert other.metrics["test_mse"] < 3 * alone.metrics["test_mse"]
    assert alone.metrics["test_mse"] < 3 * other.metrics["test_mse"]


def test_ensemble_controllability_equals_each_model_searched_alone(sine_dataset):
    task = TASKS["planar_sine"]
    env = task.env_config().make_env().unwrapped
    results = train_latent_ensemble(LatentActionConfig(model="cvae"), sine_dataset, [0, 1], STEPS, BATCH)
    decoders = [
        LatentDecoder(r.policy, r.preprocessor, r.postprocessor, env.max_joint_velocity) for r in results
    ]
    states = load_columns(sine_dataset, [OBS_STATE])[OBS_STATE]
    episodes = episode_indices(sine_dataset)
    tests = [split_by_episode(episodes, 0.1, seed)[1] for seed in (0, 1)]
    settings = EvalSettings(control_pairs=30, control_iterations=5)
    alone = [
        controllability(task, env, d, states[i], episodes[i.numpy()], settings)
        for d, i in zip(decoders, tests, strict=True)
    ]
    together = ensemble_controllability(
        task, env, decoders, [states[i] for i in tests], [episodes[i.numpy()] for i in tests], settings
    )
    assert alone[0] != alone[1]
    np.testing.assert_allclose(together, alone, rtol=1e-4)
    unfolded = EvalSettings(control_pairs=30, control_iterations=5, control_folded=False)
    direct = controllability(task, env, decoders[0], states[tests[0]], episodes[tests[0].numpy()], unfolded)
    assert direct == pytest.approx(alone[0], rel=1e-3)
    # The batched decoder gives each member its own actions.
    latent, state = torch.full((2, 4, 1), 0.5), states[tests[0][:4]].expand(2, -1, -1)
    batched = EnsembleDecoder(decoders)(latent, state)
    for e, decoder in enumerate(decoders):
        torch.testing.assert_close(batched[e], decoder(latent[e], state[e]), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "model,exact",
    [("pca", True), ("ae", True), ("vae", True), ("cae", True), ("cvae", True), ("cvae", False)],
)
def test_folded_decoder_is_the_decoder(sine_dataset, model, exact):
    task = TASKS["planar_sine"]
    env = task.env_config().make_env().unwrapped
    config = LatentActionConfig(model=model, exact_zero_input=exact)
    result = train_latent_policy(config, sine_dataset, STEPS, BATCH, seed=0)
    result.policy.model.latent_rotation.fill_(-1.0)  # as an alignment may flip an axis
    decoder = LatentDecoder(result.policy, result.preprocessor, result.postprocessor, env.max_joint_velocity)
    states = load_columns(sine_dataset, [OBS_STATE])[OBS_STATE][:50]
    sticks = torch.linspace(-1.5, 1.5, 50)[:, None]  # beyond ±1 too: clipped alike
    unclipped = decoder(sticks, states)
    decoder.low.copy_(unclipped.quantile(0.2, dim=0))  # tighter limits, so that clipping is exercised
    decoder.high.copy_(unclipped.quantile(0.8, dim=0))
    expected = decoder(sticks, states)
    torch.testing.assert_close(FoldedDecoder(decoder)(sticks, states), expected, rtol=1e-4, atol=1e-6)
    assert (expected == decoder.high).any() and (expected < decoder.high).any()


def test_ensemble_needs_a_seed(sine_dataset):
    with pytest.raises(ValueError, match="at least one seed"):
        train_latent_ensemble(LatentActionConfig(model="cae"), sine_dataset, [], STEPS, BATCH)
