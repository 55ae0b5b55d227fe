"""The `latent_action` policy: the paper's PCA, AE, VAE, cAE and cVAE embeddings."""

from lerobot_latent.policies.latent_action.configuration_latent_action import LatentActionConfig
from lerobot_latent.policies.latent_action.modeling_latent_action import LatentActionPolicy
from lerobot_latent.policies.latent_action.processor_latent_action import (
    make_latent_action_pre_post_processors,
)

__all__ = ["LatentActionConfig", "LatentActionPolicy", "make_latent_action_pre_post_processors"]
