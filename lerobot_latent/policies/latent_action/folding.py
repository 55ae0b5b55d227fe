"""Folding a decoder's affine input and output maps into its first and last linear layers.

The stick → latent map (`LatentActionModel.stick_map`), the state normalization and the action
unnormalization are affine per entry, so a decoder that applies them around its network is the same
function as the network with them folded into its first and last layers. `LatentController`,
`select_action` (`FoldedNetwork`, in NumPy) and the evaluation's `FoldedDecoder` (torch) all run folded
decoders, from this one fold.
"""

from __future__ import annotations

import numpy as np


def fold_affine_maps(
    weights: list[tuple[np.ndarray, np.ndarray]],
    latent_dim: int,
    conditional: bool,
    stick_map: np.ndarray | None,
    state_scale: np.ndarray,
    state_offset: np.ndarray,
    action_scale: np.ndarray,
    action_offset: np.ndarray,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The decoder's `(weight, bias)` per linear layer, in float64, with the maps folded in.

    Args:
        weights: The network's layers, first to last; the first takes `[latent, state]` (conditional
            models) or the latent alone.
        latent_dim: Latent dimension `d`.
        conditional: Whether the first layer also takes the (normalized) state.
        stick_map: `(d, d)` map from stick input to latent (`None`: the identity).
        state_scale, state_offset: The state normalization, `normalized = scale * state + offset`.
        action_scale, action_offset: The action unnormalization, `action = scale * normalized + offset`.
    """
    folded = [(np.array(w, dtype=np.float64), np.array(b, dtype=np.float64)) for w, b in weights]
    w0, b0 = folded[0]
    d = latent_dim
    if stick_map is not None:
        w0[:, :d] = w0[:, :d] @ np.asarray(stick_map, dtype=np.float64)
    if conditional:
        state_part = w0[:, d:]
        b0 = b0 + state_part @ np.asarray(state_offset, dtype=np.float64)
        w0[:, d:] = state_part * np.asarray(state_scale, dtype=np.float64)
    folded[0] = (w0, b0)
    w_last, b_last = folded[-1]
    scale = np.asarray(action_scale, dtype=np.float64)
    folded[-1] = (w_last * scale[:, None], b_last * scale + np.asarray(action_offset, dtype=np.float64))
    return folded


class FoldedNetwork:
    """A folded decoder network (`fold_affine_maps`) in NumPy float64, on one input or on rows: the
    network f(x, q) (x the clipped stick input, q the state; q unused by unconditioned decoders), or with
    `zero_command` the exact-zero-input decoder f(x, q) − f(0, q) + `zero_command`.

    For a conditional decoder, f(x, q) and f(0, q) run as one network of twice the width (the second
    half of each hidden layer is the z = 0 pass, the output layer takes the difference): as many NumPy
    calls as one pass, which is what a tiny network costs. For the others f(0) is a constant, folded
    into the output bias. At x = 0 the formula is exact only up to rounding; callers that need exactly
    `zero_command` there (`LatentController`, `select_action`) return it themselves.

    Args:
        layers: The folded `(weight, bias)` pairs, first to last, tanh between them.
        latent_dim: Dimension of x.
        conditional: Whether the first layer reads `[x, q]`.
        zero_command: The command at x = 0 (exact zero input), or `None`: f itself.
    """

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray]],
        latent_dim: int,
        conditional: bool,
        zero_command: np.ndarray | None = None,
    ):
        self.conditional = conditional
        self.exact = zero_command is not None
        *hidden, (w_out, b_out) = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in layers]
        if zero_command is not None and not conditional:
            at_zero = _vector_pass(hidden, (w_out, b_out), np.zeros(latent_dim))
            b_out = b_out + np.asarray(zero_command, np.float64) - at_zero
        elif zero_command is not None:
            (w0, b0), *rest = hidden
            resting = w0.copy()
            resting[:, :latent_dim] = 0.0  # the z = 0 pass: the latent columns read nothing
            hidden = [(np.vstack((w0, resting)), np.concatenate((b0, b0)))]
            for w, b in rest:
                zeros = np.zeros_like(w)
                hidden.append((np.block([[w, zeros], [zeros, w]]), np.concatenate((b, b))))
            w_out = np.hstack((w_out, -w_out))
            b_out = np.asarray(zero_command, np.float64).copy()
        self.hidden = hidden
        # An all-zero output bias (the exact decoder's usual zero command) is skipped: one call less.
        self.output = (w_out, b_out if b_out.any() else None)
        # Row inputs multiply from the left by the transposes (one matrix product per layer).
        self._transposed = [(w.T, b) for w, b in [*hidden, self.output]]

    def __call__(self, x: np.ndarray, q: np.ndarray | None) -> np.ndarray:
        """The command(s) for float64 input `x` `(d,)` and state `q` `(n,)`, or rows `(B, d)`, `(B, n)`."""
        v = np.concatenate((x, q), axis=-1) if self.conditional else x
        if v.ndim == 1:
            return _vector_pass(self.hidden, self.output, v)
        *hidden, (w_t, b) = self._transposed
        for w_h, b_h in hidden:
            v = v @ w_h
            v += b_h
            np.tanh(v, out=v)
        command = v @ w_t
        if b is not None:
            command += b
        return command


def _vector_pass(
    hidden: list[tuple[np.ndarray, np.ndarray]],
    output: tuple[np.ndarray, np.ndarray | None],
    v: np.ndarray,
) -> np.ndarray:
    """The network on one input vector: matrix-vector products, in place where it can."""
    for w, b in hidden:
        v = w.dot(v)
        v += b
        np.tanh(v, out=v)
    w, b = output
    command = w.dot(v)
    if b is not None:
        command += b
    return command
