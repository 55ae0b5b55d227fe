"""LeRobot policies of lerobot-latent."""
