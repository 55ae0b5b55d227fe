"""Closed-form fit of the `pca` embedding: the top principal directions of the (normalized) actions."""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot_latent.policies.latent_action.modeling_latent_action import LatentActionPolicy


@torch.no_grad()
def fit_pca(policy: LatentActionPolicy, normalized_actions: Tensor) -> None:
    """Set the linear encoder/decoder to the optimal rank-d reconstruction (Eckart–Young).

    The encoder projects onto the top-d principal directions; the standardized latent (the model's
    batch-norm running statistics) is set to the projections' mean and variance, so z = ±1 is one
    standard deviation along each component, as for the other models.
    """
    if policy.config.model != "pca":
        raise ValueError(f"fit_pca fits the 'pca' model, not '{policy.config.model}'.")
    d = policy.config.latent_dim
    mean = normalized_actions.mean(dim=0)
    _, _, v_t = torch.linalg.svd(normalized_actions - mean, full_matrices=False)
    components = v_t[:d]  # (d, action_dim)
    projections = (normalized_actions - mean) @ components.T
    model = policy.model
    model.encoder.weight.copy_(components)
    model.encoder.bias.copy_(-(mean @ components.T))
    model.latent_norm.running_mean.zero_()
    model.latent_norm.running_var.copy_(projections.var(dim=0, unbiased=False))
    model.decoder.weight.copy_(components.T * projections.std(dim=0, unbiased=False))
    model.decoder.bias.copy_(mean)
