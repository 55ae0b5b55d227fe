"""Fast in-memory training of the latent_action policy (`lerobot-latent-train`)."""

from lerobot_latent.training.trainer import TrainResult, train_latent_policy

__all__ = ["TrainResult", "train_latent_policy"]
