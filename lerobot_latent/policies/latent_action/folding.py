"""Folding a decoder's affine input and output maps into its first and last linear layers.

The stick → latent map (`LatentActionModel.stick_map`), the state normalization and the action
unnormalization are affine per entry, so a decoder that applies them around its network is the same
function as the network with them folded into its first and last layers. `LatentController` and the
evaluation's `FoldedDecoder` both run folded decoders, from this one fold.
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
