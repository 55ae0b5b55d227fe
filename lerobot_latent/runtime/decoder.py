"""A trained embedding as a differentiable, batched function `a = φ(z, q)` in dataset units, plus the
planar dynamics `q' = q + clip(a)·dt` in torch, for rollouts and gradient-based latent search."""

from __future__ import annotations

import copy

import torch
from lerobot.processor import PolicyProcessorPipeline
from lerobot.utils.constants import OBS_STATE
from torch import Tensor, nn

from lerobot_latent.policies.la_sa import OBS_BELIEF, LaSaPolicy
from lerobot_latent.policies.latent_action import LatentActionPolicy
from lerobot_latent.policies.latent_action.folding import fold_affine_maps
from lerobot_latent.policies.latent_action.modeling_latent_action import linear_layers, logistic_input
from lerobot_latent.policies.latent_action.processor_latent_action import (
    LatentActionSafetyStep,
    probe_affine,
    unnormalize_action,
)


class LatentDecoder(nn.Module):
    """`φ(z, q)` with the policy's state normalization and action unnormalization applied.

    Its latent input is the stick's (clipped to `±latent_range`, then calibrated and aligned as by
    `select_action`), and actions are clamped to `[low, high]`: the policy's safety limits intersected
    with the arm's joint-velocity limit, i.e. what the robot would execute.

    Args:
        policy: A trained latent_action policy conditioned on `observation.state`.
        preprocessor: Its preprocessor (normalizes the state).
        postprocessor: Its postprocessor (unnormalizes and clips the action).
        max_joint_velocity: The arm's joint-velocity limit.
    """

    def __init__(
        self,
        policy: LatentActionPolicy,
        preprocessor: PolicyProcessorPipeline,
        postprocessor: PolicyProcessorPipeline,
        max_joint_velocity: float,
    ):
        super().__init__()
        config = policy.config
        self.check_condition_keys(config.condition_keys)
        self.model = policy.model.eval()
        self.latent_dim = config.latent_dim
        self.latent_range = config.latent_range
        state_dim = config.input_features[OBS_STATE].shape[0]
        # Buffers, so that `EnsembleDecoder` stacks them with the model's.
        state_scale, state_offset = probe_affine(lambda x: preprocessor({OBS_STATE: x})[OBS_STATE], state_dim)
        action_scale, action_offset = probe_affine(
            lambda x: unnormalize_action(postprocessor, x), config.action_dim
        )
        safety = next(step for step in postprocessor.steps if isinstance(step, LatentActionSafetyStep))
        low = torch.clamp(torch.as_tensor(safety.action_min, dtype=torch.float32), min=-max_joint_velocity)
        high = torch.clamp(torch.as_tensor(safety.action_max, dtype=torch.float32), max=max_joint_velocity)
        for name, value in [
            ("state_scale", state_scale.float()),
            ("state_offset", state_offset.float()),
            ("action_scale", action_scale.float()),
            ("action_offset", action_offset.float()),
            ("low", low),
            ("high", high),
        ]:
            self.register_buffer(name, value)
        for parameter in self.model.parameters():
            parameter.requires_grad_(False)

    def check_condition_keys(self, keys: list[str]) -> None:
        """Refuse a policy conditioned on more than the state."""
        if list(keys) != [OBS_STATE]:
            raise ValueError(f"LatentDecoder needs a policy conditioned on ['{OBS_STATE}'], got {keys}.")

    def condition(self, state: Tensor) -> Tensor:
        """The decoder's condition at unnormalized states `(B, n)`."""
        return state * self.state_scale + self.state_offset

    def forward(self, latent: Tensor, state: Tensor) -> Tensor:
        """Joint velocities for stick inputs `(B, d)` at states `(B, n)` (both unnormalized)."""
        latent = self.model.stick_to_latent(latent)
        normalized = self.model.decode(latent, self.condition(state))
        action = normalized * self.action_scale + self.action_offset
        return torch.minimum(torch.maximum(action, self.low), self.high)


class BeliefDecoder(LatentDecoder):
    """`φ(z, q, b)` of an `la_sa` policy at one fixed belief `b` (default uniform: what the robot believes
    at an episode's start), as a `LatentDecoder` (e.g. to align its stick, `stick_alignment.align`).

    Args:
        policy, preprocessor, postprocessor, max_joint_velocity: As for `LatentDecoder`.
        belief: The belief over the policy's goals, `(num_goals,)`; `None`: uniform.
    """

    def __init__(self, policy: LaSaPolicy, preprocessor, postprocessor, max_joint_velocity, belief=None):
        super().__init__(policy, preprocessor, postprocessor, max_joint_velocity)
        goals = policy.config.num_goals
        belief = torch.full((goals,), 1.0 / goals) if belief is None else torch.as_tensor(belief).float()
        if belief.shape != (goals,) or not torch.isfinite(belief).all():
            raise ValueError(f"BeliefDecoder needs a finite belief over {goals} goals, got {belief}.")
        self.register_buffer("belief", belief)

    def check_condition_keys(self, keys: list[str]) -> None:
        if list(keys) != [OBS_STATE, OBS_BELIEF]:
            raise ValueError(
                f"BeliefDecoder needs a policy conditioned on ['{OBS_STATE}', '{OBS_BELIEF}'], got {keys}."
            )

    def condition(self, state: Tensor) -> Tensor:
        belief = self.belief.expand(*state.shape[:-1], len(self.belief))
        return torch.cat([super().condition(state), belief], dim=-1)


class FoldedDecoder(nn.Module):
    """A `LatentDecoder` with its input and output maps folded into the first and last linear layers: the
    same function (up to floating-point rounding) in about half the tensor operations, for searches
    that call the decoder thousands of times (`control.shoot`).

    The stick → latent map (rotation, calibration) and the state normalization are affine, and so is the
    action unnormalization; only the stick's clipping to `±latent_range` and the action limits remain.
    With `exact_zero_input`, the network's output at zero stick is subtracted as in
    `LatentActionModel.decode` (folded into the last bias for the state-blind models). The hidden
    activations are σ(2a) in place of tanh(a), their factors folded into the weights as in `TanhMLP`.

    Args:
        decoder: The decoder to fold (not modified).
    """

    def __init__(self, decoder: LatentDecoder):
        super().__init__()
        model = decoder.model
        self.latent_dim = decoder.latent_dim
        self.latent_range = decoder.latent_range
        self.conditional = model.config.is_conditional
        self.exact_zero_input = model.config.exact_zero_input
        layers = copy.deepcopy(model.decoder)
        linears = linear_layers(layers)
        with torch.no_grad():
            weights = [(m.weight.double().numpy(), m.bias.double().numpy()) for m in linears]
            folded = fold_affine_maps(
                weights,
                self.latent_dim,
                self.conditional,
                model.stick_map().numpy(),
                decoder.state_scale.numpy(),
                decoder.state_offset.numpy(),
                decoder.action_scale.numpy(),
                decoder.action_offset.numpy(),
            )
            for layer, (weight, bias) in zip(linears, folded, strict=True):
                layer.weight.copy_(torch.from_numpy(weight))
                layer.bias.copy_(torch.from_numpy(bias))
            scale, offset = decoder.action_scale.double(), decoder.action_offset.double()
            # The zero command in action units: what zero stick decodes to with `exact_zero_input`.
            zero_command = (model.zero_action.double() * scale + offset).float()
            if self.exact_zero_input and not self.conditional:
                linears[-1].bias.add_(zero_command - layers(torch.zeros(1, self.latent_dim))[0])
            for i, layer in enumerate(linears):
                factor, bias = logistic_input(layer, follows_hidden=i > 0)
                output = 2.0 if i < len(linears) - 1 else 1.0  # a hidden layer's output feeds σ(2a)
                layer.bias.copy_(output * bias)
                layer.weight.mul_(output * factor)
        self.linears = nn.ModuleList(linears)
        for parameter in self.linears.parameters():
            parameter.requires_grad_(False)
        self.register_buffer("zero_command", zero_command)
        self.register_buffer("low", decoder.low.clone())
        self.register_buffer("high", decoder.high.clone())

    def forward(self, latent: Tensor, state: Tensor) -> Tensor:
        """Joint velocities for stick inputs `(B, d)` at states `(B, n)`, as `LatentDecoder.forward`.

        Computed on the transposed inputs (one column per row, as in `TanhMLP`), returned as `(B, a)`.
        """
        latent = latent.clamp(-self.latent_range, self.latent_range).mT
        if len(self.linears) == 1:  # PCA
            return self.clamped(self.affine(self.linears[0], latent))
        first, *hidden, last = self.linears
        if not self.conditional:
            return self.clamped(self.affine(last, self.hidden(self.affine(first, latent), hidden)))
        d = self.latent_dim
        from_state = torch.addmm(first.bias[:, None], first.weight[:, d:], state.mT)
        moved = self.hidden(torch.addmm(from_state, first.weight[:, :d], latent), hidden)
        if self.exact_zero_input:
            # f(z, q) − f(0, q) + zero command: the two passes share the first layer's state part, and
            # the last (linear) layer runs once, on their difference.
            resting = self.hidden(from_state, hidden)
            return self.clamped(torch.addmm(self.zero_command[:, None], last.weight, moved - resting))
        return self.clamped(self.affine(last, moved))

    def clamped(self, action: Tensor) -> Tensor:
        """Transposed actions `(a, B)` back as rows `(B, a)`, clamped into the limits."""
        return torch.clamp(action.mT, self.low, self.high)

    @staticmethod
    def affine(layer: nn.Linear, columns: Tensor) -> Tensor:
        """`layer` applied to the columns of `columns`."""
        return torch.addmm(layer.bias[:, None], layer.weight, columns)

    @classmethod
    def hidden(cls, pre_activation: Tensor, layers: list[nn.Linear]) -> Tensor:
        """σ of the first layer's output, then the hidden `layers` each followed by σ (on columns)."""
        x = torch.sigmoid(pre_activation)
        for layer in layers:
            x = torch.sigmoid(cls.affine(layer, x))
        return x


class EnsembleDecoder(nn.Module):
    """Several `LatentDecoder`s of the same architecture evaluated as one batched function: stick inputs
    `(E, B, d)` at states `(E, B, n)` give member `e`'s joint velocities in row `e`, `(E, B, a)`.

    Args:
        decoders: The members (e.g. the seeds of one model type, each with its own processors).
    """

    def __init__(self, decoders: list[LatentDecoder] | list[FoldedDecoder]):
        super().__init__()
        if not decoders:
            raise ValueError("EnsembleDecoder needs at least one decoder.")
        self.latent_dim = decoders[0].latent_dim
        self.latent_range = decoders[0].latent_range
        if any((d.latent_dim, d.latent_range) != (self.latent_dim, self.latent_range) for d in decoders):
            raise ValueError("EnsembleDecoder members must share latent_dim and latent_range.")
        self.params, self.buffers = torch.func.stack_module_state(decoders)
        template = copy.deepcopy(decoders[0]).to("meta")
        self.members = torch.func.vmap(
            lambda params, buffers, latent, state: torch.func.functional_call(
                template, (params, buffers), (latent, state)
            )
        )

    def forward(self, latent: Tensor, state: Tensor) -> Tensor:
        return self.members(self.params, self.buffers, latent, state)


def rollout(decoder: LatentDecoder, state: Tensor, latents: Tensor, dt: float) -> Tensor:
    """States visited from `state` `(B, n)` under latents `(B, K, d)`: shape `(B, K + 1, n)`."""
    states = [state]
    for k in range(latents.shape[1]):
        states.append(states[-1] + decoder(latents[:, k], states[-1]) * dt)
    return torch.stack(states, dim=1)


def end_effector(q: Tensor, link_length: float, base: Tensor | None = None) -> Tensor:
    """Differentiable forward kinematics of one planar arm: end effector of joints `(..., n)`, `(..., 2)`."""
    angles = torch.cumsum(q, dim=-1)
    position = link_length * torch.stack([torch.cos(angles).sum(-1), torch.sin(angles).sum(-1)], dim=-1)
    return position if base is None else position + base
