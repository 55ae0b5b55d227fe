"""Reproduction of the paper's simulation study (§V): metrics, the `lerobot-latent-reproduce` pipeline,
figures and the paper's reported values."""
