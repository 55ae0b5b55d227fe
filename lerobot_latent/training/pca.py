"""Closed-form fit of the `pca` embedding: the top principal directions of the (normalized) actions about
the zero command, so that z = 0 decodes to "stop" as the proportionality term asks of every model."""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot_latent.policies.latent_action.modeling_latent_action import LatentActionPolicy


@torch.no_grad()
def fit_pca(policy: LatentActionPolicy, normalized_actions: Tensor) -> None:
    """Set the linear encoder/decoder to the optimal rank-d reconstruction through the zero command.

    With the proportionality term, the linear decoder must give `φ(α z) = α a`, so its line (or plane)
    passes through the zero command `a₀`; the best such rank-d subspace is spanned by the top singular
    vectors of `a − a₀` (Eckart–Young, uncentered); `exact_zero_input` asks the same. With
    `proportional_weight = 0` and `exact_zero_input=false` the paper's PCA about the mean is fitted
    instead. The latent is standardized (root mean square 1) and calibrated like the
    other models.
    """
    if policy.config.model != "pca":
        raise ValueError(f"fit_pca fits the 'pca' model, not '{policy.config.model}'.")
    d = policy.config.latent_dim
    model = policy.model
    through_zero = policy.config.proportional_weight > 0 or policy.config.exact_zero_input
    origin = model.zero_action if through_zero else normalized_actions.mean(dim=0)
    _, _, v_t = torch.linalg.svd(normalized_actions - origin, full_matrices=False)
    components = v_t[:d]  # (d, action_dim)
    projections = (normalized_actions - origin) @ components.T
    rms = projections.pow(2).mean(dim=0).sqrt()
    model.encoder.weight.copy_(components)
    model.encoder.bias.copy_(-(origin @ components.T))
    model.latent_norm.running_rms.copy_(rms)
    model.decoder.weight.copy_(components.T * rms)
    model.decoder.bias.copy_(origin)
    model.calibrate(projections / rms)
