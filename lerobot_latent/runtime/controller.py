"""`LatentController`: the real-time decode path from joystick latent z and joint state q to a command.

The decoder runs in NumPy with LeRobot's normalization folded into its first and last layers, so one
`step` costs a few matrix-vector products instead of a torch dispatch chain. Every command is safe:
deadband, latent clipping, zero on non-finite input or output, and clipping to the joint-velocity limits.
`step` keeps no state between calls, so threads may share one controller: with a gripper entry
(`gripper_index`), the caller holds the gripper button's state (`latch_gripper`) and passes it. The
exception is a checkpoint with a guard (`--policy.guard`, docs/guard.md): its α and its fallback's mode
are the state of one episode, kept by the controller (`reset()` starts a new one), so one arm, one
controller.
"""

from __future__ import annotations

from math import isfinite
from pathlib import Path

import numpy as np
from lerobot.processor import NormalizerProcessorStep, UnnormalizerProcessorStep
from lerobot.utils.constants import ACTION

from lerobot_latent.checkpoints.latent_checkpoint import LatentCheckpoint, load_checkpoint
from lerobot_latent.foundations.operator_input import BUTTONS
from lerobot_latent.policies.latent_action.folding import FoldedNetwork, fold_affine_maps
from lerobot_latent.policies.latent_action.guard import Guard
from lerobot_latent.policies.latent_action.modeling_latent_action import linear_layers
from lerobot_latent.policies.latent_action.processor_latent_action import LatentActionSafetyStep, probe_affine


def _affine_of(step, key: str, dim: int, is_action: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension (scale, offset) of a LeRobot (un)normalizer step (`probe_affine`)."""
    if is_action:
        inverse = isinstance(step, UnnormalizerProcessorStep)
        scale, offset = probe_affine(lambda x: step._normalize_action(x, inverse=inverse), dim)
    else:
        scale, offset = probe_affine(lambda x: step._normalize_observation({key: x}, inverse=False)[key], dim)
    return scale.numpy(), offset.numpy()


_FLOAT64 = np.dtype(np.float64)


def _find_step(pipeline, step_type):
    for step in pipeline.steps:
        if isinstance(step, step_type):
            return step
    raise ValueError(f"The checkpoint's processors have no {step_type.__name__}.")


class LatentController:
    """Maps a joystick latent `z` and the arm's state `q` to a joint-velocity command.

    Build it with `LatentController.from_pretrained(path_or_repo_id)`; then call `step(z, q)` at the
    control rate. `q` is the decoder's conditioning state (`observation.state`, or the policy's
    `condition_keys` concatenated).

    Args:
        weights: The decoder's linear layers as `(W, b)` pairs, in order, tanh between them.
        latent_dim: Dimension of z.
        state_dim: Dimension of q.
        conditional: Whether the decoder reads q (cAE, cVAE).
        state_scale: Per-dimension scale of the state normalization (normalized = scale·q + offset).
        state_offset: Per-dimension offset of the state normalization.
        action_scale: Per-dimension scale of the action unnormalization.
        action_offset: Per-dimension offset of the action unnormalization.
        action_min: Lowest command per joint (action units).
        action_max: Highest command per joint (action units).
        latent_range: z is clipped to `[-latent_range, latent_range]`.
        deadband: A latent with Euclidean norm below this gives a zero command.
        axis_transform: Optional `(latent_dim, latent_dim)` matrix applied to the (clipped) joystick axes
            before decoding: the checkpoint's stick → latent map (calibration and alignment, see
            `LatentActionModel.stick_to_latent`), times any extra user transform.
        gripper_index: The command entry the gripper button drives (the policy's
            `gripper_action_index`), or `None`.
        zero_command: With it, the command is f(z, q) − f(0, q) + `zero_command` for the decoder network
            f (the checkpoint's `exact_zero_input`: zero input decodes to exactly this command, action
            units); `None`: f(z, q) itself.
        guard: The checkpoint's guard (`Guard`, the same run-time code as `select_action`'s): the command
            becomes α·decoded + (1 − α)·fallback; `None`: no guard.
    """

    def __init__(
        self,
        weights: list[tuple[np.ndarray, np.ndarray]],
        latent_dim: int,
        state_dim: int,
        conditional: bool,
        state_scale: np.ndarray,
        state_offset: np.ndarray,
        action_scale: np.ndarray,
        action_offset: np.ndarray,
        action_min: np.ndarray,
        action_max: np.ndarray,
        latent_range: float = 1.0,
        deadband: float = 0.0,
        axis_transform: np.ndarray | None = None,
        gripper_index: int | None = None,
        zero_command: np.ndarray | None = None,
        guard: Guard | None = None,
    ):
        self.latent_dim = latent_dim
        self._guard = guard
        #: α of the last guarded step (1 without a guard).
        self.guard_alpha = 1.0
        self.state_dim = state_dim
        self.action_dim = len(action_min)
        self.latent_range = float(latent_range)
        self.deadband = float(deadband)
        self.action_min = np.asarray(action_min, dtype=np.float64)
        self.action_max = np.asarray(action_max, dtype=np.float64)
        _check_parameters(
            weights, state_scale, state_offset, action_scale, action_offset, self.action_min, self.action_max
        )
        if zero_command is not None:
            zero_command = np.array(zero_command, dtype=np.float64)
            if zero_command.shape != (self.action_dim,) or not np.all(np.isfinite(zero_command)):
                raise ValueError(
                    f"zero_command must be {self.action_dim} finite values, got {zero_command!r:.80}."
                )
        _check_range(self.latent_range, self.deadband)
        if gripper_index is not None and not 0 <= gripper_index < self.action_dim:
            raise ValueError(f"gripper_index must be in [0, {self.action_dim}), got {gripper_index}.")
        self.gripper_index = gripper_index
        if axis_transform is not None and np.shape(axis_transform) != (latent_dim, latent_dim):
            raise ValueError(
                f"axis_transform must have shape {(latent_dim, latent_dim)}, got {np.shape(axis_transform)}."
            )
        self._network = FoldedNetwork(
            fold_affine_maps(
                weights,
                latent_dim,
                conditional,
                axis_transform,
                state_scale,
                state_offset,
                action_scale,
                action_offset,
            ),
            latent_dim,
            conditional,
            zero_command,
        )
        # The command at rest (deadband, non-finite input) and at exactly zero input, within the limits.
        self._rest = np.clip(np.zeros(self.action_dim), self.action_min, self.action_max)
        self._at_zero = (
            None if zero_command is None else np.clip(zero_command, self.action_min, self.action_max)
        )

    @classmethod
    def from_checkpoint(
        cls, checkpoint: LatentCheckpoint, axis_transform: np.ndarray | None = None
    ) -> LatentController:
        """Build the controller from an already loaded checkpoint.

        `axis_transform` (optional) is applied to the joystick axes before the checkpoint's own
        calibration and alignment (e.g. `-np.eye(d)` flips the stick).
        """
        policy, config = checkpoint.policy, checkpoint.policy.config
        model = policy.model
        stick_to_latent = model.stick_map().numpy()
        if axis_transform is not None:
            axis_transform = np.asarray(axis_transform, dtype=np.float64)
            d = config.latent_dim
            if axis_transform.shape != (d, d):
                raise ValueError(f"axis_transform must have shape {(d, d)}, got {axis_transform.shape}.")
            stick_to_latent = stick_to_latent @ axis_transform
        layers = linear_layers(policy.model.decoder)
        weights = [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy()) for m in layers]
        normalizer = _find_step(checkpoint.preprocessor, NormalizerProcessorStep)
        scales, offsets = [], []
        for key in config.condition_keys:
            scale, offset = _affine_of(normalizer, key, config.input_features[key].shape[0], is_action=False)
            scales.append(scale)
            offsets.append(offset)
        unnormalizer = _find_step(checkpoint.postprocessor, UnnormalizerProcessorStep)
        action_scale, action_offset = _affine_of(unnormalizer, ACTION, config.action_dim, is_action=True)
        safety = _find_step(checkpoint.postprocessor, LatentActionSafetyStep)
        return cls(
            weights=weights,
            latent_dim=config.latent_dim,
            state_dim=config.condition_dim,
            conditional=config.is_conditional,
            state_scale=np.concatenate(scales),
            state_offset=np.concatenate(offsets),
            action_scale=action_scale,
            action_offset=action_offset,
            action_min=np.asarray(safety.action_min),
            action_max=np.asarray(safety.action_max),
            latent_range=config.latent_range,
            deadband=config.deadband,
            axis_transform=stick_to_latent,
            gripper_index=config.gripper_action_index,
            # The zero command (`normalized_zero_action`) in action units, exactly: 0 within the limits.
            zero_command=np.clip(0.0, safety.action_min, safety.action_max)
            if config.exact_zero_input
            else None,
            guard=None if policy.guard_model is None else Guard(policy.guard_model, config),
        )

    @classmethod
    def from_pretrained(
        cls, path_or_repo_id: str | Path, axis_transform: np.ndarray | None = None
    ) -> LatentController:
        """Load a latent_action checkpoint (a `pretrained_model` folder or a Hub repo id)."""
        return cls.from_checkpoint(load_checkpoint(path_or_repo_id), axis_transform=axis_transform)

    def reset(self) -> None:
        """A new episode: the guard's α and fallback mode start afresh (nothing to do without a guard)."""
        self.guard_alpha = 1.0
        if self._guard is not None:
            self._guard.reset()

    def step(
        self, z: np.ndarray, q: np.ndarray, gripper: float | None = None, buttons: np.ndarray | None = None
    ) -> np.ndarray:
        """Joint-velocity command for joystick latent `z` at state `q` (a new array, action units).

        `gripper`: the gripper button's held state (+1 closed, -1 open, 0 none yet; `latch_gripper`),
        which sets entry `gripper_index` (clipped into its limits) also in the deadband; `None` (or no
        `gripper_index`) leaves every entry to the decoder. Non-finite input gives an all-zero command
        (clipped into the limits, as the LeRobot path's safety step does).
        `buttons`: the raw buttons `(gripper, mode, done)`, read only by a guard's `end_effector`
        fallback (its mode button); `None`: none pressed. Without a guard, safe to call from several
        threads at once: every intermediate array is local to the call.
        """
        z = _as_vector(z, "z", self.latent_dim)
        q = _as_vector(q, "q", self.state_dim)
        held = self.gripper_index is not None and gripper is not None
        if held and not isfinite(gripper):
            raise ValueError(f"gripper must be a finite state (+1, -1 or 0), got {gripper}.")
        # A NaN or inf anywhere makes the dot products non-finite.
        norm_sq = z.dot(z)
        finite = isfinite(norm_sq) and isfinite(q.dot(q))
        alpha = 1.0
        if self._guard is not None:
            alpha, fallback = self._guard_step(z, q, buttons, finite)
        if not finite:
            return self._rest.copy()
        if norm_sq < self.deadband * self.deadband:
            return self._hold(self._rest, held, gripper)
        if norm_sq == 0.0 and self._at_zero is not None:
            if alpha == 1.0:
                return self._hold(self._at_zero, held, gripper)
            command = self._at_zero.copy()  # blended below, as `select_action` does
        else:
            # Inside the range ball every entry is within the range (margin: the sum's rounding), so
            # clipping would change nothing.
            limit = self.latent_range
            x = z if norm_sq < limit * limit * (1.0 - 1e-9) else np.maximum(np.minimum(z, limit), -limit)
            command = self._network(x, q)
        if alpha < 1.0:
            command *= alpha
            command += (1.0 - alpha) * fallback
        # Whatever the weights hold (an inf bias, an overflow), a non-finite output is no command.
        if not isfinite(command.dot(command)):
            return self._rest.copy()
        if held:
            command[self.gripper_index] = gripper
        np.minimum(command, self.action_max, out=command)
        np.maximum(command, self.action_min, out=command)
        return command

    def _hold(self, command: np.ndarray, held: bool, gripper: float | None) -> np.ndarray:
        """A copy of a fixed command (within the limits), with the held gripper state in its entry."""
        command = command.copy()
        if held:
            command[self.gripper_index] = gripper
            np.minimum(command, self.action_max, out=command)
            np.maximum(command, self.action_min, out=command)
        return command

    def _guard_step(
        self, z: np.ndarray, q: np.ndarray, buttons, finite: bool
    ) -> tuple[float, np.ndarray | None]:
        """α and the fallback's command of this step (`None`: no share; the guard's state advances, as in
        `select_action`)."""
        if buttons is not None:
            buttons = _as_vector(buttons, "buttons", len(BUTTONS))
        self.guard_alpha, fallback = self._guard.step_one(z, buttons, q, finite)
        return self.guard_alpha, fallback


def _as_vector(value, name: str, size: int) -> np.ndarray:
    """`value` as a float64 vector of shape `(size,)`, or a clear error for anything else."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,):
        return value
    if type(value) is not np.ndarray or value.dtype.kind not in "fiu":
        value = _numeric_array(value, name)
    if value.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {value.shape}.")
    return value.astype(np.float64, copy=False)


def _numeric_array(value, name: str) -> np.ndarray:
    """A real-valued array from a list, tuple or tensor; masked, bool, complex, text and objects refused."""
    expected = f"{name} must be a vector of real numbers (a list or NumPy array of floats)"
    if isinstance(value, np.ma.MaskedArray):
        raise TypeError(
            f"{expected}, got a masked array, whose masked entries have no value. "
            f"Pass {name}.filled(np.nan) to get a zero command for missing input."
        )
    if getattr(value, "requires_grad", False):
        raise TypeError(
            f"{name} is a torch tensor that requires grad, which NumPy cannot read; pass {name}.detach() "
            "(a command needs no gradient)."
        )
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{expected}, got {type(value).__name__} ({error}).") from error
    if array.dtype.kind not in "fiu":
        kind = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "bytes", "O": "Python objects"}
        got = kind.get(array.dtype.kind, array.dtype)
        raise TypeError(f"{expected}, got {got} ({type(value).__name__} {value!r:.60}).")
    return array


def _check_range(latent_range: float, deadband: float) -> None:
    if not (isfinite(latent_range) and latent_range > 0):
        raise ValueError(f"latent_range must be a finite positive number, got {latent_range}.")
    if not (isfinite(deadband) and deadband >= 0):
        raise ValueError(f"deadband must be a finite non-negative number, got {deadband}.")


def _check_parameters(weights, state_scale, state_offset, action_scale, action_offset, low, high) -> None:
    """Refuse non-finite decoder weights, normalization or limits, and limits that contradict each other."""
    named = {
        f"decoder layer {i} {kind}": p
        for i, (w, b) in enumerate(weights)
        for kind, p in (("weight", w), ("bias", b))
    }
    named.update(
        state_scale=state_scale,
        state_offset=state_offset,
        action_scale=action_scale,
        action_offset=action_offset,
        action_min=low,
        action_max=high,
    )
    for name, values in named.items():
        if not np.all(np.isfinite(np.asarray(values, dtype=np.float64))):
            raise ValueError(f"The controller's {name} has non-finite values; the checkpoint is unusable.")
    if low.shape != high.shape or low.shape != np.shape(action_offset):
        raise ValueError(
            f"action_min {low.shape}, action_max {high.shape} and the decoder output "
            f"{np.shape(action_offset)} must have the same length."
        )
    if np.any(low > high):
        raise ValueError(f"action_min must not exceed action_max (dimensions {np.flatnonzero(low > high)}).")
