"""The latent_action policy: registration, the five models, safety of select_action, save/load."""

import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from lerobot_latent.policies.latent_action import LatentActionConfig, LatentActionPolicy
from lerobot_latent.policies.latent_action.configuration_latent_action import MODELS
from lerobot_latent.policies.latent_action.modeling_latent_action import linear_layers, make_mlp

STATE, ACTION, LATENT = "observation.state", "action", "observation.latent"


def make_config(model: str = "cvae", **kwargs) -> LatentActionConfig:
    return LatentActionConfig(
        model=model,
        input_features={STATE: PolicyFeature(type=FeatureType.STATE, shape=(5,))},
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
        **kwargs,
    )


def make_stats():
    vec = torch.ones(5)
    return {
        STATE: {"mean": torch.zeros(5), "std": vec, "min": -vec, "max": vec},
        ACTION: {"mean": torch.zeros(5), "std": 0.5 * vec, "min": -0.3 * vec, "max": 0.3 * vec},
    }


def test_plugin_registers_with_lerobot_factories():
    assert PreTrainedConfig.get_choice_class("latent_action") is LatentActionConfig
    assert get_policy_class("latent_action") is LatentActionPolicy
    pre, post = make_pre_post_processors(make_config(), dataset_stats=make_stats())
    assert [step.__class__.__name__ for step in post.steps][1] == "LatentActionSafetyStep"


@pytest.mark.parametrize("model", MODELS)
def test_every_model_trains_and_decodes(model):
    policy = LatentActionPolicy(make_config(model))
    batch = {STATE: torch.randn(32, 5), ACTION: torch.randn(32, 5)}
    loss, info = policy.forward(batch)
    loss.backward()
    assert torch.isfinite(loss) and ("kl" in info) == (model in ("vae", "cvae"))
    assert policy.encode(batch).shape == (32, 1)
    assert policy.reconstruct(batch).shape == (32, 5)
    action = policy.select_action({STATE: torch.randn(4, 5), LATENT: torch.zeros(4, 1)})
    assert action.shape == (4, 5)


@pytest.mark.parametrize("num_layers", [2, 3, 4])
def test_the_mlp_is_the_tanh_network_of_its_parameters(num_layers):
    """TanhMLP (σ form, transposed products) computes the plain tanh `nn.Sequential` of the same layers
    with the same gradients (in float64: the algebra; in float32: to its rounding), for any leading
    dimensions of the input."""
    torch.manual_seed(0)
    mlp = make_mlp(6, 30, 5, num_layers).double()
    for layer in linear_layers(mlp):  # weights large enough for tanh to saturate in places
        torch.nn.init.normal_(layer.weight, std=1.0)
        torch.nn.init.normal_(layer.bias, std=1.0)
    x = torch.randn(3, 16, 6, dtype=torch.float64)
    got, expected = mlp(x), torch.nn.Sequential.forward(mlp, x)
    assert got.shape == (3, 16, 5)
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12)
    grads = [torch.autograd.grad(out.square().sum(), list(mlp.parameters())) for out in (got, expected)]
    for fast, plain in zip(*grads, strict=True):
        torch.testing.assert_close(fast, plain, rtol=1e-10, atol=1e-10)
    assert mlp(x[:0]).shape == (0, 16, 5) and mlp(x[0, 0]).shape == (5,)
    single = mlp.float()(x.float())  # outputs up to ~10 here: float32 rounds at ~1e-5 (as does the plain one)
    torch.testing.assert_close(single.double(), expected, rtol=1e-5, atol=1e-4)


def output_constant(policy: LatentActionPolicy) -> torch.nn.Linear:
    """Make the decoder network output the constant b = (0.1, −0.2, 0.3, 0, 0.5); its output layer."""
    last = linear_layers(policy.model.decoder)[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.1, -0.2, 0.3, 0.0, 0.5]))
    return last


@pytest.mark.parametrize("model", MODELS)
def test_the_proportional_term_asks_for_the_stop_command_at_zero_input(model):
    """Without `exact_zero_input`, a decoder that outputs `b` everywhere, on demonstrations that all
    stand still (a = a₀): the scaled copy and the zero-input copy each miss a₀ by ‖b − a₀‖², so the
    term is (1 + zero_input_weight) times that."""
    config = make_config(model)
    config.zero_input_weight = 10.0
    config.exact_zero_input = False
    policy = LatentActionPolicy(config, dataset_stats=make_stats())
    last = output_constant(policy)
    stop = policy.model.zero_action
    _, info = policy.forward({STATE: torch.randn(16, 5), ACTION: stop.expand(16, 5).clone()})
    expected = torch.mean((last.bias - stop) ** 2).item()
    assert info["recon_loss"] == pytest.approx(expected, rel=1e-5)
    assert info["proportional_loss"] == pytest.approx((1 + 10.0) * expected, rel=1e-5)


@pytest.mark.parametrize("model", MODELS)
def test_exact_zero_input_decodes_zero_to_the_stop_command_at_every_state(model):
    """With `exact_zero_input` (the default), φ(0, s) is the zero command exactly, whatever the weights."""
    policy = LatentActionPolicy(make_config(model), dataset_stats=make_stats()).eval()
    with torch.no_grad():
        for parameter in policy.model.decoder.parameters():
            parameter.normal_()  # far from "stop" at z = 0 by themselves
    states = torch.randn(64, 5)
    stop = policy.model.zero_action.expand(64, 5)
    assert not torch.allclose(policy.model.network(torch.zeros(64, 1), states), stop, atol=1e-2)
    assert torch.equal(policy.model.decode(torch.zeros(64, 1), states), stop)
    small = policy.model.decode(torch.full((64, 1), 1e-4), states)
    assert (small - stop).abs().max() < 1e-2  # continuous at zero: small input, small motion


@pytest.mark.parametrize("model", MODELS)
def test_exact_zero_input_is_trained_through(model):
    """The loss sees φ = f − f(0, s) + a₀: a network with a constant output decodes every latent to a₀,
    so on demonstrations that all stand still both terms are zero, whatever the constant."""
    policy = LatentActionPolicy(make_config(model), dataset_stats=make_stats())
    output_constant(policy)
    stop = policy.model.zero_action
    _, info = policy.forward({STATE: torch.randn(16, 5), ACTION: stop.expand(16, 5).clone()})
    assert info["recon_loss"] == pytest.approx(0.0, abs=1e-12)
    assert info["proportional_loss"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("model,conditional", [("ae", False), ("vae", False), ("cae", True), ("cvae", True)])
def test_only_conditional_decoders_read_the_state(model, conditional):
    policy = LatentActionPolicy(make_config(model)).eval()
    z = torch.full((2, 1), 0.5)
    action = policy.select_action({STATE: torch.randn(2, 5), LATENT: z})
    assert torch.allclose(action[0], action[1], atol=1e-6) != conditional


def test_latent_input_is_declared_as_an_observation_feature():
    config = make_config(latent_dim=2)
    LatentActionPolicy(config)
    assert config.input_features[LATENT].shape == (2,)


def test_missing_latent_key_names_it():
    policy = LatentActionPolicy(make_config())
    with pytest.raises(KeyError, match="observation.latent"):
        policy.select_action({STATE: torch.zeros(1, 5)})


def test_wrong_latent_size_is_refused():
    policy = LatentActionPolicy(make_config())
    with pytest.raises(ValueError, match="entries per row"):
        policy.select_action({STATE: torch.zeros(1, 5), LATENT: torch.zeros(1, 3)})


def test_pipeline_zeroes_non_finite_inputs_clips_latents_and_actions():
    config = make_config("cae")
    policy = LatentActionPolicy(config).eval()
    pre, post = make_pre_post_processors(config, dataset_stats=make_stats())
    state = torch.randn(5, 5)
    state[3, 2] = float("inf")
    z = torch.tensor([[0.5], [float("nan")], [1.0], [0.2], [25.0]])
    action = post(policy.select_action(pre({STATE: state, LATENT: z})))
    assert torch.all(action[1] == 0) and torch.all(action[3] == 0)
    assert torch.all(action.abs() <= 0.3 + 1e-6)  # the demonstrated action range
    clipped = post(policy.select_action(pre({STATE: state[[2, 2]], LATENT: torch.tensor([[1.0], [25.0]])})))
    assert torch.allclose(clipped[0], clipped[1])


def test_configured_action_limits_override_the_dataset_range():
    config = make_config("cae", action_min=[-0.01] * 5, action_max=[0.01] * 5)
    policy = LatentActionPolicy(config).eval()
    pre, post = make_pre_post_processors(config, dataset_stats=make_stats())
    action = post(policy.select_action(pre({STATE: torch.randn(8, 5), LATENT: torch.ones(8, 1)})))
    assert action.abs().max() <= 0.01 + 1e-7


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"model": "gan"}, "must be one of"),
        ({"num_layers": 7}, "2, 3 or 4"),
        ({"latent_dim": 5}, "smaller than the action dimension"),
        ({"action_min": [0.0, 0.0]}, "needs 5 values"),
    ],
)
def test_bad_configs_are_explained(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LatentActionPolicy(make_config(**kwargs))


def test_dataset_without_state_or_action_is_refused():
    config = LatentActionConfig(
        input_features={"observation.environment_state": PolicyFeature(type=FeatureType.ENV, shape=(3,))},
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,))},
    )
    with pytest.raises(ValueError, match="observation.state"):
        LatentActionPolicy(config)
    config = LatentActionConfig(
        input_features={STATE: PolicyFeature(type=FeatureType.STATE, shape=(5,))}, output_features={}
    )
    with pytest.raises(ValueError, match="no 'action' feature"):
        LatentActionPolicy(config)


def test_save_and_load_roundtrip(tmp_path):
    policy = LatentActionPolicy(make_config("cvae", latent_dim=2)).eval()
    policy.save_pretrained(tmp_path)
    assert {"config.json", "model.safetensors"} <= {p.name for p in tmp_path.iterdir()}
    loaded = LatentActionPolicy.from_pretrained(tmp_path).eval()
    batch = {STATE: torch.randn(3, 5), LATENT: torch.randn(3, 2)}
    torch.testing.assert_close(policy.select_action(batch), loaded.select_action(batch))
    assert loaded.config.model == "cvae" and loaded.config.latent_dim == 2


def test_model_card_names_task_model_and_dataset():
    policy = LatentActionPolicy(make_config("cvae", task="feed the user", repo_id="me/feed_cvae"))
    card = policy.generate_model_card("me/feed_data", "latent_action", None, None)
    text = str(card)
    assert "cVAE" in text and "feed the user" in text and "me/feed_data" in text and "me/feed_cvae" in text


@pytest.mark.parametrize(
    "batch,match",
    [
        ({STATE: torch.zeros(1, 5), LATENT: torch.tensor(0.5)}, "'observation.latent' is a scalar"),
        ({STATE: torch.zeros(1, 4), LATENT: torch.zeros(1, 1)}, "'observation.state' must have 5 entries"),
        ({STATE: torch.zeros(2, 5), LATENT: torch.zeros(3, 1)}, "3 rows in 'observation.latent' but 2"),
        ({STATE: torch.zeros(1, 5), LATENT: ["0.5"]}, "'observation.latent' must hold real numbers"),
        ({STATE: torch.zeros(1, 5), LATENT: torch.tensor([True])}, "'observation.latent' must hold real"),
    ],
)
def test_bad_select_action_inputs_are_explained(batch, match):
    policy = LatentActionPolicy(make_config("cae")).eval()
    with pytest.raises(ValueError, match=match):
        policy.select_action(batch)


@pytest.mark.parametrize(
    "batch,match",
    [
        ({STATE: torch.zeros(1, 5), LATENT: None}, "'observation.latent' must hold real numbers, got None"),
        ({STATE: torch.zeros(1, 5), LATENT: "0.5"}, "'observation.latent' must hold real numbers, got <U3"),
        ({STATE: None, LATENT: torch.zeros(1, 1)}, "'observation.state' must hold real numbers, got None"),
        (
            {STATE: torch.zeros(1, 5), LATENT: [[1j]]},
            "'observation.latent' must hold real numbers, got complex",
        ),
    ],
)
def test_bad_inputs_on_the_lerobot_path_are_explained(batch, match):
    config = make_config("cae")
    pre, _ = make_pre_post_processors(config, dataset_stats=make_stats())
    with pytest.raises(ValueError, match=match):
        pre(batch)


def test_missing_state_names_it():
    policy = LatentActionPolicy(make_config("cae")).eval()
    with pytest.raises(KeyError, match="needs 'observation.state'"):
        policy.select_action({LATENT: torch.zeros(1, 1)})


def test_numpy_and_float64_inputs_are_accepted():
    config = make_config("cae")
    policy = LatentActionPolicy(config).eval()
    pre, post = make_pre_post_processors(config, dataset_stats=make_stats())
    state, z = torch.randn(3, 5), torch.tensor([[0.5], [-0.3], [0.9]])
    expected = policy.select_action({STATE: state, LATENT: z})
    for cast in (lambda t: t.numpy(), lambda t: t.double(), lambda t: t.double().numpy()):
        torch.testing.assert_close(policy.select_action({STATE: cast(state), LATENT: cast(z)}), expected)
    through_pipeline = post(policy.select_action(pre({STATE: state.double(), LATENT: z.double()})))
    torch.testing.assert_close(
        through_pipeline.float(), post(policy.select_action(pre({STATE: state, LATENT: z})))
    )
    unbatched = policy.select_action({STATE: state[0].numpy(), LATENT: z[0].numpy()})
    torch.testing.assert_close(unbatched, expected[:1])


def test_deadband_applies_on_the_lerobot_path():
    config = make_config("cae", deadband=0.1)
    policy = LatentActionPolicy(config).eval()
    pre, post = make_pre_post_processors(config, dataset_stats=make_stats())
    z = torch.tensor([[0.099], [-0.099], [0.101], [0.0], [-0.5]])
    action = post(policy.select_action(pre({STATE: torch.randn(5, 5), LATENT: z})))
    assert torch.all(action[:2] == 0) and torch.all(action[3] == 0)
    assert torch.all(action[[2, 4]].abs().sum(-1) > 0)
