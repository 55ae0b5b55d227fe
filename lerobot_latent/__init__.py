"""lerobot-latent: learned latent actions (Losey et al., ICRA 2020) as a LeRobot policy plugin."""
