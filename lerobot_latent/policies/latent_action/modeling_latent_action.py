"""The latent-action autoencoders of Losey et al. (ICRA 2020, §IV) as a LeRobot policy.

    encoder ψ(s, a) → z            (PCA: ψ(a); AE, cAE)      or → (μ, log σ²)   (VAE, cVAE)
    decoder φ'(z) → â              (PCA, AE, VAE)            or  φ(z, s) → â    (cAE, cVAE)
    loss = ‖a − â‖² + kl_weight · KL(N(μ, σ²) ‖ N(0, 1))   (the paper's; the KL term only for VAEs)
         + proportional_weight · (‖α·a − φ(α·z, s)‖² + zero_input_weight · ‖a₀ − φ(0, s)‖²),  α ~ U[0, 1]
                                    (scaled inputs scale the action; zero input stops, at every state)

With `exact_zero_input` (the default) the decoder is φ(z, s) = f(z, s) − f(0, s) + a₀ for the network f,
in training and at run time, so z = 0 gives exactly the zero command a₀ and the last term vanishes.

All tensors here are normalized by the policy's processors (α·a means the scaled action in action
units, so it interpolates between a and the zero command a₀). `select_action` maps the operator's stick
input (`config.latent_key`) onto the latent (clipping, calibration, alignment) and decodes it with the
current conditioning state; with `gripper_action_index` the gripper button's latched state sets that
action entry.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from huggingface_hub import ModelCard, hf_hub_download
from huggingface_hub.constants import CONFIG_NAME
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.processor import NormalizerProcessorStep
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_latent.foundations.operator_input import GRIPPER, OBS_BUTTONS, latch_gripper
from lerobot_latent.policies.latent_action.configuration_latent_action import LatentActionConfig
from lerobot_latent.policies.latent_action.folding import FoldedNetwork, fold_affine_maps
from lerobot_latent.policies.latent_action.guard import (
    Guard,
    GuardModel,
    dataset_states,
    fit_familiarity,
    guard_inputs,
    make_fallback,
)
from lerobot_latent.policies.latent_action.model_card import make_model_card
from lerobot_latent.policies.latent_action.processor_latent_action import (
    action_limits,
    normalization_affines,
)
from lerobot_latent.policies.latent_action.relabel import VelocitySemantics, relabel
from lerobot_latent.policies.safe_loading import SafeLoadingPolicy


def as_rows(value: Any, key: str, width: int, dtype: np.dtype) -> np.ndarray:
    """`value` (tensor, NumPy array or list of reals) as a `(B, width)` array of `dtype`, else an error."""
    if isinstance(value, np.ma.MaskedArray):
        raise ValueError(f"'{key}' is a masked array; fill it (e.g. .filled(np.nan)) for a zero action.")
    if isinstance(value, Tensor):
        if value.dtype == torch.bool or value.is_complex():
            raise ValueError(f"'{key}' must hold real numbers, got a {value.dtype} tensor.")
        value = value.detach().cpu()
        array = (value.float() if value.dtype == torch.bfloat16 else value).numpy()
    else:
        array = np.asarray(value)
        if array.dtype.kind not in "fiu":
            raise ValueError(f"'{key}' must hold real numbers, got {array.dtype} values ({value!r:.60}).")
    if array.ndim == 0:
        raise ValueError(f"'{key}' is a scalar; give it shape (batch, {width}) or ({width},).")
    rows = array.reshape(1, -1) if array.ndim == 1 else array
    if rows.ndim != 2 or rows.shape[-1] != width:
        raise ValueError(
            f"'{key}' must have {width} entries per row, shape (batch, {width}), "
            f"got shape {tuple(array.shape)}."
        )
    return rows.astype(dtype, copy=False)


def linear_layers(module: nn.Module) -> list[nn.Linear]:
    """The linear layers of `module` in order (a decoder's: first to output layer)."""
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class TanhMLP(nn.Sequential):
    """Linear layers with tanh between them, computed the fast way on the CPU; the same function of the
    same parameters as the plain `nn.Sequential` (to float32 rounding).

    - tanh(a) = 2σ(2a) − 1, and the factors fold into the weights: the layer after a hidden one sees
      W·tanh(a) + b = 2W·σ(2a) + (b − W·1). Each hidden activation is then one σ, which PyTorch
      vectorizes on the CPU; its tanh is several times slower.
    - The rows are the columns of the products (W·xᵀ): the long side of every matrix product is the
      batch, not a feature dimension as small as the action's.

    `scripts/bench_layers.py` times a training step against `nn.Sequential`. The `nn.Tanh` children
    document the architecture and keep the plain `nn.Sequential`'s layout (and checkpoint keys).
    """

    def forward(self, x: Tensor) -> Tensor:
        *hidden, last = linear_layers(self)
        rows = x.reshape(-1, x.shape[-1]).mT
        for i, layer in enumerate(hidden):
            factor, bias = logistic_input(layer, follows_hidden=i > 0)
            # σ(2a) of this layer's output a (the factors are addmm's alpha and beta)
            rows = torch.sigmoid(torch.addmm(bias[:, None], layer.weight, rows, beta=2, alpha=2 * factor))
        factor, bias = logistic_input(last, follows_hidden=bool(hidden))
        out = torch.addmm(bias[:, None], last.weight, rows, alpha=factor).mT
        return out.reshape(*x.shape[:-1], last.out_features)


def logistic_input(layer: nn.Linear, follows_hidden: bool) -> tuple[float, Tensor]:
    """The factor on `layer`'s weight and its bias when its input is σ(2a) in place of tanh(a),
    W·tanh(a) + b = 2W·σ(2a) + (b − W·1); 1 and its own bias when it follows no hidden layer."""
    if not follows_hidden:
        return 1.0, layer.bias
    return 2.0, layer.bias - layer.weight.sum(dim=1)


def make_mlp(in_dim: int, hidden_dim: int, out_dim: int, num_layers: int) -> TanhMLP:
    """`num_layers` linear layers with tanh between them (the paper's encoder/decoder shape)."""
    dims = [in_dim] + [hidden_dim] * (num_layers - 1) + [out_dim]
    layers: list[nn.Module] = []
    for i, (d_in, d_out) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
        layers.append(nn.Linear(d_in, d_out))
        if i < num_layers - 1:
            layers.append(nn.Tanh())
    return TanhMLP(*layers)


class LatentScaleNorm(nn.Module):
    """Divides each latent dimension by its root mean square: the batch's in training (tracked as a
    running estimate), the running estimate at inference. It standardizes the scale of a deterministic
    latent, as the VAE prior does for the variational ones, without moving zero (so z = 0 can mean "stop"
    even when every demonstration moves the same way).

    Args:
        dim: Latent dimensions.
        momentum: Weight of the newest batch in the running estimate.
        eps: Added to the mean square before the square root.
    """

    def __init__(self, dim: int, momentum: float = 0.1, eps: float = 1e-5):
        super().__init__()
        self.momentum = momentum
        self.eps = eps
        self.register_buffer("running_rms", torch.ones(dim))

    def forward(self, latent: Tensor) -> Tensor:
        if not self.training:
            return latent / self.running_rms
        rms = latent.pow(2).mean(dim=0).add(self.eps).sqrt()
        with torch.no_grad():
            self.running_rms.lerp_(rms, self.momentum)
        return latent / rms


class RunTimeDecoder(NamedTuple):
    """What `select_action` decodes with: the decoder as a NumPy `FoldedNetwork` on stick inputs (the
    stick map folded in, normalized state in, normalized action out) and the buffers it reads, in float64."""

    network: FoldedNetwork
    zero_action: np.ndarray
    gripper_affine: np.ndarray | None
    dtype: torch.dtype
    numpy_dtype: np.dtype
    device: torch.device


class LatentActionModel(nn.Module):
    """Encoder and decoder of one of the five embeddings (see module docstring)."""

    def __init__(self, config: LatentActionConfig, condition_dim: int, action_dim: int):
        super().__init__()
        self.config = config
        d = config.latent_dim
        if config.model == "pca":
            self.encoder = nn.Linear(action_dim, d)
            self.decoder = nn.Linear(d, action_dim)
        else:
            encoder_out = 2 * d if config.is_variational else d
            decoder_in = d + condition_dim if config.is_conditional else d
            self.encoder = make_mlp(
                condition_dim + action_dim, config.hidden_dim, encoder_out, config.num_layers
            )
            self.decoder = make_mlp(decoder_in, config.hidden_dim, action_dim, config.num_layers)
        if config.exact_zero_input:
            # f(z, s) − f(0, s) cancels the output bias: held at zero rather than left to drift on the
            # rounding noise of its (exactly cancelling) gradients.
            output_bias = linear_layers(self.decoder)[-1].bias
            nn.init.zeros_(output_bias)
            output_bias.requires_grad_(False)
        # Deterministic latents are standardized so that training sees the same latent scale for every
        # model; the VAE's prior already does this for the variational ones.
        self.latent_norm = None if config.is_variational else LatentScaleNorm(d)
        # The stick → latent map: full deflection along stick axis i is `latent_rotation[:, i]` (the
        # alignment, identity until aligned) scaled per latent dimension by `latent_scale` (the
        # calibration, tracked during training).
        self.register_buffer("latent_scale", torch.ones(d))
        self.register_buffer("latent_rotation", torch.eye(d))
        # The zero command (clipped into the action limits), normalized: the target of α = 0.
        self.register_buffer("zero_action", torch.zeros(action_dim))
        if config.gripper_action_index is not None:
            # The gripper entry's normalization (normalized = scale * value + offset), from the stats.
            self.register_buffer("gripper_affine", torch.tensor([1.0, 0.0]))
        self._linear = linear_layers(self.decoder)
        buffers = ["latent_scale", "latent_rotation", "zero_action"]
        if config.gripper_action_index is not None:
            buffers.append("gripper_affine")
        #: Where `run_time_decoder` reads each tensor it depends on: (a module's dictionary, name).
        self._run_time_sources = [
            *[(layer._parameters, name) for layer in self._linear for name in ("weight", "bias")],
            *[(self._buffers, name) for name in buffers],
        ]
        self._run_time: tuple[tuple, RunTimeDecoder] | None = None

    def encode(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor | None]:
        """Return the latent (the posterior mean for VAEs) and, for VAEs, the log-variance."""
        if self.config.model == "pca":
            out = self.encoder(action)
        else:
            out = self.encoder(torch.cat([state, action], dim=-1))
        if self.config.is_variational:
            mean, log_var = out.chunk(2, dim=-1)
            return mean, log_var.clamp(-10.0, 10.0)
        return self.latent_norm(out), None

    def network(self, latent: Tensor, state: Tensor) -> Tensor:
        """The decoder network f(z, s) for conditional models, f(z) otherwise."""
        if self.config.is_conditional:
            return self.decoder(torch.cat([latent, state], dim=-1))
        return self.decoder(latent)

    def decode(self, latent: Tensor, state: Tensor) -> Tensor:
        """φ(z, s) for conditional models, φ'(z) otherwise: with `exact_zero_input`, the network's output
        less its output at z = 0, plus the zero command (one network pass over both)."""
        if not self.config.exact_zero_input:
            return self.network(latent, state)
        moved, resting = self.network(
            torch.cat([latent, torch.zeros_like(latent)]), torch.cat([state, state])
        ).chunk(2)
        return moved - resting + self.zero_action

    def stick_map(self) -> Tensor:
        """The one stick → latent map `M = diag(latent_scale) · latent_rotation`, `(d, d)`: a stick input
        `x` (clipped to `±latent_range`) is the latent `M x`. `select_action`, the evaluation's decoders
        and `LatentController` all use it. In float64: the product of the float32 buffers, exactly."""
        return self.latent_scale.double()[:, None] * self.latent_rotation.double()

    def run_time_decoder(self) -> RunTimeDecoder:
        """The decoder `select_action` runs (`RunTimeDecoder`): the same function as `stick_to_latent`
        then `decode` (within float rounding), without a torch call per layer.

        In eval mode it is kept between calls and rebuilt when a tensor it reads is replaced or changed
        through torch (loading a state dict, an in-place update, a move to another device or dtype),
        and whenever the mode changes; in training mode (where an optimizer may update the weights
        without torch noticing, as fused Adam does) it is rebuilt on every call.
        """
        # Looked up in the modules' own dictionaries (cheaper than attribute access on a module).
        tensors = [store[name] for store, name in self._run_time_sources]
        if self.training:
            return self._fold_decoder(tensors[0])
        key = (self.config.exact_zero_input, *[(t._version, t.data_ptr()) for t in tensors])
        cached = self._run_time
        if cached is None or cached[0] != key:
            cached = self._run_time = (key, self._fold_decoder(tensors[0]))
        return cached[1]

    def train(self, mode: bool = True) -> LatentActionModel:
        """`nn.Module.train`; also drops the kept `run_time_decoder`."""
        self._run_time = None
        return super().train(mode)

    def _fold_decoder(self, parameter: Tensor) -> RunTimeDecoder:
        config, d = self.config, self.config.latent_dim
        layers = [
            (m.weight.detach().cpu().double().numpy(), m.bias.detach().cpu().double().numpy())
            for m in self._linear
        ]
        action_dim, state_dim = layers[-1][1].shape[0], layers[0][0].shape[1] - d
        folded = fold_affine_maps(
            layers,
            d,
            config.is_conditional,
            self.stick_map().cpu().numpy(),
            np.ones(state_dim),
            np.zeros(state_dim),
            np.ones(action_dim),
            np.zeros(action_dim),
        )
        zero_action = self.zero_action.detach().cpu().double().numpy()
        gripper = None
        if config.gripper_action_index is not None:
            gripper = self.gripper_affine.detach().cpu().double().numpy()
        return RunTimeDecoder(
            network=FoldedNetwork(
                folded, d, config.is_conditional, zero_action if config.exact_zero_input else None
            ),
            zero_action=zero_action,
            gripper_affine=gripper,
            dtype=parameter.dtype,
            numpy_dtype=torch.empty(0, dtype=parameter.dtype).numpy().dtype,
            device=parameter.device,
        )

    def stick_to_latent(self, stick: Tensor) -> Tensor:
        """The latent of a stick input: clipped to `±latent_range`, rotated, then calibrated."""
        limit = self.config.latent_range
        return stick.clamp(-limit, limit) @ self.stick_map().to(stick.dtype).T

    def latent_to_stick(self, latent: Tensor) -> Tensor:
        """The (unclipped) stick input that gives `latent`: the inverse of `stick_to_latent`."""
        return (latent / self.latent_scale) @ self.latent_rotation

    @torch.no_grad()
    def calibrate(self, latent: Tensor, momentum: float = 1.0) -> None:
        """Move `latent_scale` towards the `calibration_quantile` of |latent| per dimension, by `momentum`
        (1: set it from these latents; training tracks it batch by batch with a small momentum)."""
        magnitude, level = latent.detach().abs(), self.config.calibration_quantile
        # The 1-quantile is the maximum: the same value without the sort (it runs at every training step).
        quantile = magnitude.amax(dim=0) if level == 1 else torch.quantile(magnitude, level, dim=0)
        self.latent_scale.lerp_(quantile.clamp_min(1e-6), momentum)


class LatentActionPolicy(SafeLoadingPolicy, PreTrainedPolicy):
    """LeRobot policy wrapping `LatentActionModel`: trains on (state, action) pairs, acts from (z, state)."""

    config_class = LatentActionConfig
    name = "latent_action"

    def __init__(self, config: LatentActionConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        if config.task is None and dataset_meta is not None and dataset_meta.tasks is not None:
            config.task = "; ".join(list(dataset_meta.tasks.index)[:3])
        self.config = config
        self.model = LatentActionModel(config, config.condition_dim, config.action_dim)
        if dataset_stats is not None:
            self.set_statistics(dataset_stats)
        self._gripper_state: np.ndarray | None = None
        self.relabel_dt: float | None = None
        self.relabel_velocity_of: tuple[int | None, ...] | None = None
        if config.relabel_copies:
            self.relabel_velocity_of = self.check_velocity_semantics()
            if dataset_stats is not None and dataset_meta is not None:
                self.set_relabel_frame(dataset_stats, dataset_meta.fps)
        #: The guard's checkpoint tensors (`config.guard`), its run-time state, and the last step's α.
        self.guard_model: GuardModel | None = None
        self._guard: Guard | None = None
        self.guard_alpha: np.ndarray | None = None
        if config.guard != "off":
            self.guard_model = GuardModel(config)
            if dataset_stats is not None:
                self.guard_model.set_units(config, dataset_stats)
                make_fallback(config, self.guard_model.units())  # a fallback that cannot work stops here
                if dataset_meta is not None and not config.guard_states:
                    self.fit_guard(*dataset_states(dataset_meta.root))

    def set_statistics(self, dataset_stats: dict) -> None:
        """Store what the model takes from the dataset statistics: the normalized zero command and, with
        `gripper_action_index`, the gripper entry's normalization (both trainers call it; the fast one
        again when it recomputes the statistics without non-finite frames)."""
        self.model.zero_action.copy_(normalized_zero_action(self.config, dataset_stats))
        if self.config.gripper_action_index is not None:
            self.model.gripper_affine.copy_(gripper_affine(self.config, dataset_stats))

    def fit_guard(self, states: np.ndarray, episodes: np.ndarray) -> None:
        """Fit the guard's familiarity model on training states `(n, d)` (state units) and their episode
        indices, and store it (`config.guard_states` becomes its size). Both trainers call it: LeRobot's
        through `__init__` on every episode of the dataset, `lerobot-latent-train` on its training split."""
        parts = fit_familiarity(self.config, states, episodes)
        self.config.guard_states = len(parts.states)
        self.guard_model.set_parts(parts)
        self._guard = None

    def guard_runtime(self) -> Guard:
        """The guard at run time (built from the checkpoint's tensors on first use)."""
        if self._guard is None:
            self._guard = Guard(self.guard_model, self.config)
        return self._guard

    def check_velocity_semantics(self) -> tuple[int | None, ...]:
        """The task's declaration (`config.relabel_task`), checked against the action and state sizes."""
        velocity_of = self.config.action_velocity_of()
        state_dim = self.config.input_features[OBS_STATE].shape[0]
        if len(velocity_of) != self.config.action_dim or any(
            i is not None and not 0 <= i < state_dim for i in velocity_of
        ):
            raise ValueError(
                f"--policy.relabel_task={self.config.relabel_task} declares velocities {velocity_of} for "
                f"{self.config.action_dim} action and {state_dim} state entries; it was not recorded with "
                "this task: set the task the dataset was recorded with."
            )
        return velocity_of

    def set_relabel_frame(self, dataset_stats: dict, fps: float) -> None:
        """Store what relabeling needs to work in state and action units: the normalization's affine
        maps of `observation.state` and `action`, the action limits and the step 1 / `fps` (buffers not
        saved with the checkpoint; both trainers set them from the training statistics)."""
        config = self.config
        affines = normalization_affines(config, dataset_stats, (OBS_STATE,))
        state, action = affines[OBS_STATE], affines[ACTION]
        low, high = action_limits(config, dataset_stats)
        for name, value in (
            ("relabel_state_affine", torch.stack(state)),
            ("relabel_action_affine", torch.stack(action)),
            ("relabel_limits", torch.tensor([low, high], dtype=torch.float64)),
        ):
            self.register_buffer(name, value.float(), persistent=False)
        self.relabel_dt = 1.0 / fps

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, **kwargs):
        """LeRobot's `from_pretrained`; a checkpoint saved before `exact_zero_input` existed (its
        config.json lacks the field) decodes as it was trained: with the network itself."""
        policy = super().from_pretrained(pretrained_name_or_path, **kwargs)
        if "exact_zero_input" not in saved_config(pretrained_name_or_path, kwargs):
            policy.config.exact_zero_input = False
            for parameter in policy.model.decoder.parameters():
                parameter.requires_grad_(True)
        if policy.guard_model is not None:
            policy._guard = None
            try:
                policy.guard_runtime()  # a malformed guard is refused at load, not at the first step
            except ValueError as error:
                raise ValueError(f"{pretrained_name_or_path}: {error}") from None
        return policy

    def generate_model_card(
        self, dataset_repo_id: str, model_type: str, license: str | None, tags: list[str] | None
    ) -> ModelCard:
        """The Hub model card (used by `push_model_to_hub`): names the task, the embedding and the dataset."""
        return make_model_card(
            model=self.config.model,
            task=self.config.task,
            dataset_repo_id=dataset_repo_id,
            repo_id=self.config.repo_id,
            latent_dim=self.config.latent_dim,
            action_dim=self.config.action_dim,
            latent_key=self.config.latent_key,
            condition_keys=self.config.condition_keys,
            conditional=self.config.is_conditional,
            license=license,
            tags=tags,
        )

    def get_optim_params(self) -> dict:
        return self.parameters()

    def reset(self) -> None:
        """Start new episodes: the gripper button's latched state (with `gripper_action_index`) and the
        guard's state (α and the fallback's mode) are cleared; otherwise the policy is stateless."""
        self._gripper_state = None
        self.guard_alpha = None
        if self._guard is not None:
            self._guard.reset()

    def gripper_state(self, batch: dict[str, Any], rows: int) -> np.ndarray:
        """Latch this step's gripper button (`observation.buttons`; none pressed if absent) into the
        per-row gripper state, and return it."""
        if self._gripper_state is None or len(self._gripper_state) != rows:
            self._gripper_state = np.zeros(rows)
        if OBS_BUTTONS in batch:
            buttons = batch[OBS_BUTTONS]
            buttons = buttons.detach().cpu().numpy() if isinstance(buttons, Tensor) else np.asarray(buttons)
            buttons = buttons.reshape(rows, -1)
            self._gripper_state = latch_gripper(buttons[:, GRIPPER], self._gripper_state)
        return self._gripper_state

    def branch(self, rows: int, mode: int | None = None) -> LatentActionPolicy:
        """Itself without a guard: the policy is stateless, so probing candidate inputs cannot change it
        (one mode: 0). With a guard, a copy whose guard state is row 0's (in the fallback's `mode`)."""
        if self.guard_model is None:
            if mode not in (None, 0):
                raise ValueError(f"A latent_action policy has one mode (0), got mode {mode}.")
            return self
        branch = copy.copy(self)
        branch._guard = self.guard_runtime().branch(rows, mode)
        return branch

    def dataset_keys(self) -> list[str]:
        """The dataset columns training reads: `config.condition_keys` and the action."""
        return list(dict.fromkeys([*self.config.condition_keys, ACTION]))

    def condition(self, batch: dict[str, Tensor]) -> Tensor:
        """The conditioning state: `config.condition_keys` concatenated."""
        return torch.cat([batch[key] for key in self.config.condition_keys], dim=-1)

    def training_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The rows the loss sees. A batch whose `observation.state` holds a window of frames
        (`config.observation_delta_indices`, with relabeling) gives its current frame and, in training
        mode, `relabel_copies` noisy relabeled copies of every row (`relabel.py`); any other
        batch is returned as it is."""
        keys = list(dict.fromkeys([*self.config.condition_keys, ACTION]))
        if OBS_STATE not in batch or batch[OBS_STATE].ndim != 3:
            return batch
        offsets = self.config.observation_delta_indices
        now = offsets.index(0)
        current = {key: batch[key][:, now] if batch[key].ndim == 3 else batch[key] for key in keys}
        if not self.training:
            return current
        if self.relabel_dt is None:
            raise RuntimeError(
                "--policy.relabel_copies: the policy has no normalization statistics to relabel with; "
                "build it with dataset statistics (make_policy(..., ds_meta=...)) or call set_relabel_frame."
            )
        state_scale, state_offset = self.relabel_state_affine
        action_scale, action_offset = self.relabel_action_affine
        noisy, labels, source = relabel(
            (batch[OBS_STATE] - state_offset) / state_scale,
            offsets,
            (current[ACTION] - action_offset) / action_scale,
            VelocitySemantics(self.relabel_velocity_of, self.relabel_dt),
            self.config.relabel_copies,
            self.config.relabel_sigma,
            *self.relabel_limits,
        )
        copies = {key: current[key][source] for key in keys}
        copies[OBS_STATE] = noisy * state_scale + state_offset
        copies[ACTION] = labels * action_scale + action_offset
        return {key: torch.cat([current[key], copies[key]]) for key in keys}

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Training loss on a normalized batch of (state, action) pairs (module docstring), with
        noisy-state relabeling when `config.relabel_copies` (`training_batch`)."""
        terms = self.loss_terms(self.training_batch(batch))
        return terms.pop("loss"), {name: value.item() for name, value in terms.items()}

    def loss_terms(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The training loss (`"loss"`) and its terms as tensors, without leaving torch (so that
        `torch.func.vmap` can train an ensemble through it, see `training/ensemble.py`)."""
        state, action = self.condition(batch), batch[ACTION]
        mean, log_var = self.model.encode(state, action)
        if log_var is not None and self.training:
            latent = mean + torch.randn_like(mean) * torch.exp(0.5 * log_var)
        else:
            latent = mean
        if self.training:
            self.model.calibrate(mean, momentum=0.01)
        alpha = torch.rand(len(latent), 1, device=latent.device)
        # One network pass over the batch, its scaled copy and its zero-input copy f(0, s) (tiny MLPs
        # cost per call, not per row): z = 0 must stop the arm at every state, not only where a draw of
        # α happens to be small.
        decoded = self.model.network(
            torch.cat([latent, alpha * latent, torch.zeros_like(latent)]), torch.cat([state, state, state])
        )
        reconstruction, scaled, stopped = decoded.chunk(3)
        zero = self.model.zero_action
        if self.config.exact_zero_input:
            # φ(z, s) = f(z, s) − f(0, s) + a₀ is exact at z = 0: only the α·z part of the term remains.
            reconstruction, scaled = reconstruction - stopped + zero, scaled - stopped + zero
            zero_input_loss = torch.zeros((), device=action.device)
        else:
            zero_input_loss = nn.functional.mse_loss(stopped, zero.expand_as(stopped))
        recon_loss = nn.functional.mse_loss(reconstruction, action)
        proportional_loss = (
            nn.functional.mse_loss(scaled, alpha * action + (1 - alpha) * zero)
            + self.config.zero_input_weight * zero_input_loss
        )
        loss = recon_loss + self.config.proportional_weight * proportional_loss
        terms = {"recon_loss": recon_loss, "proportional_loss": proportional_loss}
        if log_var is not None:
            kl = -0.5 * torch.mean(torch.sum(1 + log_var - mean.pow(2) - log_var.exp(), dim=-1))
            loss = loss + self.config.kl_weight * kl
            terms["kl"] = kl
        return {"loss": loss, **terms}

    @torch.no_grad()
    def reconstruct(self, batch: dict[str, Tensor]) -> Tensor:
        """Deterministic reconstruction â = φ(ψ(s, a), s) of a normalized batch (posterior mean for VAEs)."""
        state = self.condition(batch)
        latent, _ = self.model.encode(state, batch[ACTION])
        return self.model.decode(latent, state)

    @torch.no_grad()
    def calibrate(self, batch: dict[str, Tensor]) -> None:
        """Set the calibration exactly from a normalized batch of demonstrations (e.g. the whole training
        set; during training it is only tracked batch by batch)."""
        self.model.calibrate(self.encode(batch))

    @torch.no_grad()
    def encode(self, batch: dict[str, Tensor]) -> Tensor:
        """The latent action of each (state, action) pair (posterior mean for VAEs)."""
        latent, _ = self.model.encode(self.condition(batch), batch[ACTION])
        return latent

    def operator_input(self, batch: dict[str, Any]) -> tuple[Tensor, Tensor]:
        """The operator's latent `(B, latent_dim)` and the conditioning state `(B, condition_dim)` as
        tensors of the model's dtype (`operator_rows`)."""
        decoder = self.model.run_time_decoder()
        latent, state = self.operator_rows(batch, decoder.numpy_dtype)
        return torch.from_numpy(latent).to(decoder.dtype), torch.from_numpy(state).to(decoder.dtype)

    def operator_rows(self, batch: dict[str, Any], dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
        """The operator's latent `(B, latent_dim)` and the conditioning state `(B, condition_dim)` as
        float64 arrays of values rounded to `dtype` (the model's).

        Accepts tensors, NumPy arrays or lists of any real dtype, batched or one unbatched row; anything
        else raises an error naming the key and the expected shape.
        """
        features = self.config.input_features
        key = self.config.latent_key
        if key not in batch:
            raise KeyError(
                f"select_action needs the operator's latent input under '{key}' "
                f"(shape (batch, {self.config.latent_dim})), but the batch only has {sorted(batch)}. "
                "Evaluate on an env with an operator (not --env.operator.type=none); if the batch has "
                "'observation.robot_state', the checkpoint's preprocessor predates its 'operator_input' step."
            )
        try:
            latent = as_rows(batch[key], key, self.config.latent_dim, dtype)
        except ValueError as error:
            raise ValueError(
                f"{error} The operator's stick needs latent_dim = {self.config.latent_dim} axes: "
                f"set --env.operator_axes={self.config.latent_dim}, or use a policy with that latent_dim."
            ) from None
        states = []
        for name in self.config.condition_keys:
            if name not in batch:
                raise KeyError(
                    f"select_action needs '{name}' (shape (batch, {features[name].shape[0]})) to decode the "
                    f"latent, but the batch only has {sorted(batch)}."
                )
            rows = as_rows(batch[name], name, features[name].shape[0], dtype)
            if rows.shape[0] != latent.shape[0]:
                raise ValueError(
                    f"select_action got {latent.shape[0]} rows in '{key}' but {rows.shape[0]} in '{name}'; "
                    "give one state per latent."
                )
            states.append(rows)
        state = states[0] if len(states) == 1 else np.concatenate(states, axis=-1)
        return latent.astype(np.float64), state.astype(np.float64)

    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Decode the operator's stick input into a (normalized) action of shape `(B, action_dim)`.

        The input is clipped to `±latent_range`, then calibrated and aligned (`stick_to_latent`), and
        decoded (`decode`) by the same function in NumPy (`LatentActionModel.run_time_decoder`: one
        network with the stick map folded in, float64, within float rounding of the torch modules). Rows
        whose input lies inside the deadband, or whose input or state is not finite, come out as NaN,
        which the postprocessor's `latent_action_safety` step turns into a zero action. (A zero
        *command* is a zero in action units, which is not zero in the normalized units returned here, so
        it is written after the unnormalizer.) With `exact_zero_input`, an input of exactly zero gives
        exactly the normalized zero command. With `gripper_action_index`, that entry is the latched
        gripper state (`gripper_state`), and deadband rows are the zero command with it (non-finite rows
        stay all zero). This is the same rule as `LatentController.step`, so both paths give the same
        command.
        """
        decoder = self.model.run_time_decoder()
        latent, state = self.operator_rows(batch, decoder.numpy_dtype)
        # Squared norms: non-finite exactly for rows with a NaN or inf (float32 values cannot overflow
        # a float64 square).
        norm_sq = np.einsum("ij,ij->i", latent, latent)
        finite = np.isfinite(norm_sq + np.einsum("ij,ij->i", state, state))
        if not finite.all():
            latent = np.where(finite[:, None], latent, 0.0)
            state = np.where(finite[:, None], state, 0.0)
            norm_sq = np.where(finite, norm_sq, 0.0)
        limit = self.config.latent_range
        # Inside the range ball every entry is within the range (margin: the sum's rounding).
        if norm_sq.max(initial=0.0) >= limit * limit * (1.0 - 1e-9):
            latent = np.clip(latent, -limit, limit)
        action = decoder.network(latent, state)
        if decoder.network.exact and not norm_sq.all():
            action[norm_sq == 0.0] = decoder.zero_action
        if self.guard_model is not None:
            action = self.guarded(batch, latent, state, action, finite)
        resting = norm_sq < self.config.deadband * self.config.deadband
        index = self.config.gripper_action_index
        if index is None:
            stopped = resting | ~finite
            if stopped.any():
                action[stopped] = np.nan
        else:
            resting &= finite
            gripper = self.gripper_state(batch, len(action))
            action[resting] = decoder.zero_action
            scale, offset = decoder.gripper_affine
            action[:, index] = scale * gripper + offset
            action[~finite] = np.nan
        return torch.from_numpy(action.astype(decoder.numpy_dtype)).to(decoder.device)

    def guarded(
        self,
        batch: dict[str, Any],
        stick: np.ndarray,
        state: np.ndarray,
        action: np.ndarray,
        valid: np.ndarray,
    ) -> np.ndarray:
        """α·φ + (1 − α)·fallback, normalized (`guard.py`); the step's α is kept in `guard_alpha`."""
        stick, buttons, raw = guard_inputs(
            batch, torch.from_numpy(stick), torch.from_numpy(state), self.guard_model
        )
        alpha, fallback = self.guard_runtime().step(stick, buttons, raw, valid)
        self.guard_alpha = alpha
        units = self._guard.units
        fallback = fallback * units["action_scale"] + units["action_offset"]
        return alpha[:, None] * action + (1.0 - alpha[:, None]) * fallback

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """A chunk of one action, `(B, 1, action_dim)`."""
        return self.select_action(batch).unsqueeze(1)


def saved_config(pretrained_name_or_path, kwargs: dict) -> dict:
    """The fields of a checkpoint's saved config.json (a local folder or a Hub repo id), as saved."""
    path = Path(pretrained_name_or_path)
    if not path.is_dir():
        download = {
            key: kwargs[key] for key in ("revision", "cache_dir", "force_download", "token") if key in kwargs
        }
        path = Path(hf_hub_download(str(pretrained_name_or_path), CONFIG_NAME, **download)).parent
    return json.loads((path / CONFIG_NAME).read_text())


def gripper_affine(config: LatentActionConfig, dataset_stats: dict) -> Tensor:
    """`(scale, offset)` of the gripper entry's normalization: normalized = scale * value + offset."""
    scale, offset = normalization_affines(config, dataset_stats)[ACTION]
    index = config.gripper_action_index
    return torch.stack([scale[index], offset[index]]).float()


def normalized_zero_action(config: LatentActionConfig, dataset_stats: dict) -> Tensor:
    """The zero command, clipped into the action limits, in the policy's normalized action units.

    Clipping matters for entries that never pass through zero (e.g. a gripper button held at +1): their
    "no command" is the nearest demonstrated value, as the safety step would output.
    """
    low, high = action_limits(config, dataset_stats)
    zero = torch.zeros(config.action_dim).clamp(torch.as_tensor(low), torch.as_tensor(high))
    normalizer = NormalizerProcessorStep(
        features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
    )
    return normalizer._normalize_action(zero.float(), inverse=False).float()
